"""The README's "Python API" snippet runs as printed."""

from __future__ import annotations

import contextlib
import io
import json
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def python_api_snippet() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1
    return blocks[0]


def test_the_snippet_is_ten_lines_of_calls():
    code = [ln for ln in python_api_snippet().splitlines() if ln and not ln.startswith("from ")]
    assert len(code) <= 10
    for action in ("calibrate(", "reconstruct(", "fly("):
        assert any(action in ln for ln in code)


@pytest.mark.slow
def test_the_python_api_snippet_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(python_api_snippet(), "README.md", "exec"), {})
    printed = out.getvalue()
    # the demo camera's truth is fx = 600 px; the rendered pair's rotation is known exactly
    fx, rot = re.match(r"fx ([\d.]+) px, rotation error ([\d.]+)°, (\w+)", printed).groups()[:2]
    assert float(fx) == pytest.approx(600.0, abs=2.0)
    assert float(rot) < 0.1
    assert printed.strip().endswith("reached")
    assert (tmp_path / "camera.yaml").is_file()
    flight = json.loads((tmp_path / "flight" / "flight.json").read_text())
    assert flight["status"] == "reached"
