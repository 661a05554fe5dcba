"""teleop-design: design the controller of a force-reflecting teleoperator.

Linear models of master and slave (:mod:`teleop_design.models`) feed analyses
(:mod:`teleop_design.analysis`) that choose the gains Kp, Kf and Kd. Everything is SI.
"""

import os as _os
import sys as _sys

if "numpy" not in _sys.modules:
    # Every matrix here is small (at most a few hundred rows): BLAS threads only add overhead,
    # and on a busy 2-core machine they make small eigenvalue calls tens of times slower. Only
    # when teleop-design is the first to load numpy, and never over an explicit setting.
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

try:
    from .errors import ModelError, ParameterError, ProblemFileError, RequestError, TeleopError
    from .params import PRESETS, Params, preset
except (KeyboardInterrupt, ImportError) as _exc:  # Ctrl-C as the command starts: 130
    from .errors import interrupted_while_loading, is_interrupt

    if is_interrupt(_exc):
        interrupted_while_loading()
    raise

_LAZY = ("Channel", "ClosedLoop", "Effector", "Teleoperator")


def __getattr__(name: str) -> object:
    # The models load numpy and scipy (most of a second): only when first used, so that the
    # command starts at once and Ctrl-C while it loads is reported as an interruption.
    if name in _LAZY:
        from . import models

        return getattr(models, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__version__ = "0.1.0"

__all__ = [
    "Channel", "ClosedLoop", "Effector", "ModelError", "PRESETS", "ParameterError", "Params",
    "ProblemFileError", "RequestError", "Teleoperator", "TeleopError", "preset",
]
