"""Linear models: effectors, channels, the teleoperator and its closed loop."""

from .channel import CHANNEL_MODELS, Channel
from .closed_loop import Affine, ClosedLoop, DelayedTerm, LoopPlant, Realized, close_loop
from .device import PORTS, Device, Ports, StateSpaceDevice, Table1Device, as_device
from .digital import DigitalController, SampledLoop, sample_loop
from .effector import ORDERS, effector_plant
from .lti import Block, Signal
from .system import CHANNELS, GAIN_UNITS, GAINS, Effector, System, Teleoperator, as_loop

__all__ = [
    "Affine", "Block", "CHANNELS", "CHANNEL_MODELS", "Channel", "ClosedLoop", "DelayedTerm",
    "Device", "DigitalController", "Effector", "SampledLoop", "sample_loop", "PORTS", "Ports", "StateSpaceDevice", "Table1Device", "as_device", "GAINS", "GAIN_UNITS", "LoopPlant", "ORDERS", "Realized", "Signal", "System",
    "Teleoperator", "as_loop", "close_loop", "effector_plant",
]
