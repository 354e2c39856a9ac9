"""The README's Python example runs as written and prints what it says."""

import contextlib
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python example"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(blocks[0], "README.md", "exec"), {})
    m = re.search(r"balance estimate ([\d.]+) kPa, true ([\d.]+) kPa", out.getvalue())
    assert m, out.getvalue()
    est, true = float(m.group(1)), float(m.group(2))
    assert abs(est - true) <= 0.05 * true
