"""``python -m comparisons.paper``: the sweep report (:mod:`comparisons.paper.cli`)."""

from lattice.cli import exit_now

from .cli import main

exit_now(main())      # no teardown of the modules (lattice.cli.exit_now)
