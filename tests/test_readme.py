"""The README stays true: its Python example runs, its commands exist."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has a Python example"
    monkeypatch.chdir(tmp_path)
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "ur5.npz").is_file()


def test_readme_commands():
    text = README.read_text()
    assert 'pip install -e ".[test]" && smc-pin paper' in text
    assert "\npytest\n" in text
