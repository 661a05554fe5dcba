"""Channel models: what the signals between master and slave pass through.

A channel maps the position measured on one side to the desired position of the other.
The desired velocity is the time derivative of the channel's output, so a channel adds no
state for the velocity. Rational channels (``none``, ``lag``, ``pade``) are realised as
state space; the pure delay ``delay`` is kept exact and enters the closed loop as a delayed
term (``E dx/dt = A x(t) + Σ A_τ x(t − τ)``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError
from ..ranges import CHANNEL_RANGES, ranges_checked

__all__ = ["Channel", "CHANNEL_MODELS", "Realization"]

ChannelModel = Literal["none", "lag", "pade", "delay"]
CHANNEL_MODELS: tuple[str, ...] = ("none", "lag", "pade", "delay")
"""The channel models: no channel, first-order lag, Padé approximant, pure delay."""


@dataclass(frozen=True)
class Realization:
    """State-space form ``dz/dt = A z + B x``, ``y = C z + D x`` of a rational channel."""

    A: NDArray[np.float64]
    B: NDArray[np.float64]
    C: NDArray[np.float64]
    D: float


@dataclass(frozen=True)
class Channel:
    """One direction of the master–slave link.

    Parameters
    ----------
    model
        ``"none"`` (direct), ``"lag"`` (``T dy/dt = x − y``, the paper's section 5),
        ``"pade"`` (Padé approximant of ``e^(−sT)`` of the given order) or ``"delay"``
        (the pure delay ``e^(−sT)``, analysed exactly).
    T
        Time constant or delay, s. ``T = 0`` is the direct channel.
    order
        Padé order (numerator and denominator degree), 1 to 10; ignored otherwise.
    extra_delay
        A pure delay (s) in series with the model, kept exact: how delay margins are posed
        (the smallest extra delay that destabilizes).
    """

    model: ChannelModel = "none"
    T: float = 0.0
    order: int = 3
    extra_delay: float = 0.0

    def __post_init__(self) -> None:
        if self.model not in CHANNEL_MODELS:
            raise ModelError(
                f"channel model must be one of {', '.join(CHANNEL_MODELS)}, got {self.model!r}",
                key="channel.model",
            )
        if isinstance(self.T, bool) or not isinstance(self.T, (int, float)):
            raise ModelError(f"channel T must be a number of seconds, got {self.T!r}", key="channel.T")
        if isinstance(self.T, int) and abs(self.T) > 10**300:
            raise ModelError(f"channel T must be at most {CHANNEL_RANGES['T'].high:g} s, got an "
                             f"integer of {len(str(self.T))} digits", key="channel.T")
        if ranges_checked() and self.T not in CHANNEL_RANGES["T"]:
            raise ModelError(
                f"channel T is outside its range ({CHANNEL_RANGES['T'].describe()}), got "
                f"{self.T!r}", key="channel.T",
            )
        if not math.isfinite(self.T) or self.T < 0:
            raise ModelError(
                f"channel T must be finite and non-negative (s), got {self.T!r}", key="channel.T"
            )
        object.__setattr__(self, "T", float(self.T))
        d = self.extra_delay
        if isinstance(d, int) and abs(d) > 10**300:
            d = math.inf
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d < 0:
            raise ModelError(
                f"channel extra_delay must be finite and non-negative (s), got {d!r}",
                key="channel.extra_delay",
            )
        object.__setattr__(self, "extra_delay", float(d))
        if self.model == "pade" and (
            isinstance(self.order, bool) or not isinstance(self.order, int) or not 1 <= self.order <= 10
        ):
            raise ModelError(
                f"Padé order must be an integer from 1 to 10, got {self.order!r}",
                key="channel.order",
            )

    @property
    def delay(self) -> float:
        """The exact delay this channel adds (s): ``T`` for ``delay``, plus ``extra_delay``."""
        return (self.T if self.model == "delay" else 0.0) + self.extra_delay

    @property
    def n_states(self) -> int:
        """Number of states the channel adds to the model."""
        return self.realization().A.shape[0]

    def realization(self) -> Realization:
        """State-space form of the rational part (the identity for ``none`` and ``delay``).

        The Padé approximant is built in normalised time ``sT`` and rescaled, so its
        matrices stay well conditioned for any ``T``.
        """
        if self.model in ("none", "delay") or self.T == 0:
            return Realization(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), 1.0)
        if self.model == "lag":
            return Realization(
                np.array([[-1.0 / self.T]]), np.array([[1.0 / self.T]]), np.array([[1.0]]), 0.0
            )
        a, b, c, d = _controller_form(*pade_coefficients(self.order))
        # Normalised time: e^(−s') with s' = sT, so A scales by 1/T and B with it.
        return Realization(a / self.T, b / self.T, c, d)

    def frequency_response(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """The channel's transfer function at ``s = jω`` (ω in rad/s)."""
        s = 1j * np.asarray(omega, dtype=float)
        extra = np.exp(-s * self.extra_delay)
        if self.T == 0 or self.model == "none":
            return extra * np.ones_like(s)
        if self.model == "delay":
            return extra * np.exp(-s * self.T)
        if self.model == "lag":
            return extra / (1.0 + s * self.T)
        num, den = pade_coefficients(self.order)
        x = s * self.T
        return extra * np.polyval(num, x) / np.polyval(den, x)


def pade_coefficients(order: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Numerator and denominator (highest power first) of the [n/n] Padé approximant of e^(−x).

    The closed form: ``a_k = (2n − k)! n! / ((2n)! k! (n − k)!)``, numerator ``Σ a_k (−x)^k``,
    denominator ``Σ a_k x^k`` (the diagonal case p = q = n of the Padé approximant of the
    exponential, Golub & Van Loan, *Matrix Computations*, 3rd ed., §11.3.1).
    """
    n = order
    a = np.array(
        [
            math.factorial(2 * n - k) * math.factorial(n)
            / (math.factorial(2 * n) * math.factorial(k) * math.factorial(n - k))
            for k in range(n + 1)
        ]
    )
    num = a * (-1.0) ** np.arange(n + 1)
    return num[::-1].copy(), a[::-1].copy()


def _controller_form(
    num: NDArray[np.float64], den: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """Controller canonical form of ``num/den`` (equal degrees ``n ≥ 1``, highest power
    first): the one ``scipy.signal.tf2ss`` gives, with the same floating-point operations
    (so bitwise the same matrices), without importing ``scipy.signal`` (about 1 s).

    Both are divided by ``den[0]``; ``A`` has ``−den[1:]`` as its first row and ones below
    the diagonal, ``B = e₁``, ``C = num[1:] − num[0] den[1:]``, ``D = num[0]``.
    """
    num = np.asarray(num, float) / den[0]
    den = np.asarray(den, float) / den[0]
    k = len(den)
    a = np.vstack([-den[1:][None, :], np.eye(k - 2, k - 1)])
    b = np.eye(k - 1, 1)
    c = (num[1:] - num[0] * den[1:])[None, :]
    return a, b, c, float(num[0])
