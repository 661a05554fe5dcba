"""The README's Python runs as written: every indented block that starts with an import."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _blocks() -> list[tuple[int, str]]:
    """``(line, code)`` of each indented block of the README whose first line imports."""
    lines = (ROOT / "README.md").read_text(encoding="utf-8").split("\n")
    out = []
    i = 0
    while i < len(lines):
        if lines[i].startswith(("    import ", "    from ")) and (i == 0 or not lines[i - 1].strip()):
            start, code = i + 1, []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                code.append(lines[i][4:])
                i += 1
            out.append((start, "\n".join(code)))
        i += 1
    return out


BLOCKS = _blocks()


def test_the_readme_has_its_python_blocks():
    # the five-line design, the analyses, the user-device design
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("line,code", BLOCKS, ids=[f"README:{n}" for n, _ in BLOCKS])
def test_a_readme_block_runs_as_written(line, code):
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]
    if "design(" in code:  # a design block prints its verdict last: the recommendation holds
        assert res.stdout.split()[-1] == "True", res.stdout[-500:]
