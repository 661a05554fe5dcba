"""teleop-design: design the controller of a force-reflecting teleoperator.

Linear models of master and slave (:mod:`teleop_design.models`) feed analyses
(:mod:`teleop_design.analysis`) that choose the gains Kp, Kf and Kd. Everything is SI.
"""

from .errors import ModelError, ParameterError, ProblemFileError, RequestError, TeleopError
from .models import Channel, ClosedLoop, Effector, Teleoperator
from .params import PRESETS, Params, preset

__version__ = "0.1.0"

__all__ = [
    "Channel", "ClosedLoop", "Effector", "ModelError", "PRESETS", "ParameterError", "Params",
    "ProblemFileError", "RequestError", "Teleoperator", "TeleopError", "preset",
]
