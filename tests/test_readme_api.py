"""The README's Python API example runs as written and prints what it promises."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_api_example_runs():
    text = README.read_text()
    section = text.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    lines = out.getvalue().split("\n")
    got = {ln.split()[0]: ln.split()[1:] for ln in lines if ln.strip()}
    assert set(got) == {"lattice", "fem"}
    for name, (conv, angle, ratio) in got.items():
        assert conv == "True", name
        # a one-lobe d-cone: opening angle between the contact gap's and the exact 139 deg
        assert 80 < float(angle) < 139, (name, angle)
        assert 0.1 < float(ratio) < 0.7, (name, ratio)
