"""The public API: what ``import teleop_design`` gives, lazily, and the README's five lines."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import teleop_design

ROOT = Path(__file__).resolve().parents[1]


def _fresh(code: str) -> str:
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, cwd=ROOT)
    assert res.returncode == 0, res.stderr[-2000:]
    return res.stdout.strip()


def test_importing_the_package_loads_no_numerics() -> None:
    # the command starts at once: numpy, scipy and the models load on first use
    out = _fresh("import sys, teleop_design; "
                 "print(sorted(m for m in ('numpy', 'scipy', 'teleop_design.models') "
                 "if m in sys.modules))")
    assert out == "[]"


@pytest.mark.parametrize("name", teleop_design.__all__)
def test_every_exported_name_resolves_to_what_its_module_defines(name) -> None:
    import importlib

    value = getattr(teleop_design, name)
    module = teleop_design._API.get(name)
    if module is not None:
        assert value is getattr(importlib.import_module(module, "teleop_design"), name)
    assert name in dir(teleop_design)


def test_design_is_the_function_whatever_was_imported_first() -> None:
    # importing the design methods first binds the subpackage on the package: it is named
    # ``synthesis`` so that it never shadows the function ``design``
    out = _fresh("import teleop_design.synthesis.front, teleop_design.cli\n"
                 "from teleop_design import design, pareto_front\n"
                 "print(callable(design), design.__module__, pareto_front.__module__)")
    assert out == "True teleop_design.synthesis.api teleop_design.synthesis.front"


def test_unknown_names_are_attribute_errors() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        teleop_design.nonsense  # noqa: B018
    assert not hasattr(teleop_design, "Design")
