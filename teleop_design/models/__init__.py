"""Linear models: effectors, channels, the teleoperator and its closed loop."""

from .channel import CHANNEL_MODELS, Channel
from .closed_loop import Affine, ClosedLoop, LoopPlant, Realized, close_loop
from .effector import ORDERS, effector_plant
from .lti import Block, Signal
from .system import GAIN_UNITS, GAINS, Effector, System, Teleoperator

__all__ = [
    "Affine", "Block", "CHANNEL_MODELS", "Channel", "ClosedLoop", "Effector", "GAINS",
    "GAIN_UNITS", "LoopPlant", "ORDERS", "Realized", "Signal", "System", "Teleoperator",
    "close_loop", "effector_plant",
]
