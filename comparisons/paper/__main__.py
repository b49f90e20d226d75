"""``python -m comparisons.paper``: the sweep report (:mod:`comparisons.paper.cli`)."""

from .cli import main

raise SystemExit(main())
