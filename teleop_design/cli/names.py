"""The command's constants, in a module that imports nothing: ``teleop-design --help`` builds
its parser from these without loading numpy, scipy or the library (the commands' modules are
imported when a command runs). The modules that use them import them from here."""

from __future__ import annotations

PROG = "teleop-design"
"""The command's name, as its messages start."""

PLOT_SUFFIXES: tuple[str, ...] = (".png", ".pdf", ".svg")
"""File types ``locus --plot`` writes."""

MANIFEST = ".teleop-design-outputs"
"""File in a ``reproduce --out`` directory listing the files teleop-design wrote there."""

DEFAULT_DESIGN = "design_default.toml"
"""The problem ``teleop-design design`` designs without a file (in ``teleop_design/problems``)."""

EXIT_METHOD_FAILED = 4
"""Exit status of ``pareto`` and ``design`` when the design method failed (see
:mod:`teleop_design.cli.design`)."""
