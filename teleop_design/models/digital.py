"""Digital controllers: the control law run by a computer at a sample period ``Ts``.

The model (``docs/digital.md``):

- Every measurement the law reads is sampled at ``t_k = k Ts`` (the paper's one "digital
  control system interposed between the two subsystems", section 5).
- The command computed from the samples of ``t_k`` reaches the actuator after the computation
  delay ``τc`` (0 to ``Ts``) and is held (zero-order hold) until the next one arrives.
- A channel's exact delay ``T`` delays the part of a command that the other side's samples
  make: it reaches the actuator at ``t_k + τc + T``. With ``τc + T = m Ts + φ``
  (``0 <= φ < Ts``) the loop keeps ``m + 1`` past values of that part (the whole samples) and
  the fraction ``φ`` splits the sample period (the modified z-transform): both are exact.
- ``Kd`` reads a velocity: the backward difference ``(x_k − x_{k−1}) / Ts`` of the sampled
  position (``"difference"``), that difference through a first-order low-pass of cutoff
  ``ωc`` (``"filtered"``: ``v_k = a v_{k−1} + (1 − a)(x_k − x_{k−1}) / Ts``,
  ``a = e^{−ωc Ts}``, unit gain at DC), or the device's velocity output sampled
  (``"measured"``).
- A measurement that feeds through from the command (a force sensor on the second-order
  effector) reads the command held just before ``t_k``.
- Lag and Padé channels stay continuous filters ahead of the sampler.

The plant ``x' = A x + Bu u + Bw w`` is discretized exactly over each piece of the period on
which the held command is constant. The loop's state at ``t_k`` is
``ξ_k = [x(t_k); controller memory]`` and::

    ξ_{k+1} = F ξ_k + Fw w(t_k) + [∫_0^Ts e^{A(Ts−σ)} Bw w(t_k + σ) dσ; 0]

with ``F`` and ``Fw`` affine in the gains (each gain multiplies its structure matrix in every
command part): the unit-circle counterpart of :class:`~teleop_design.models.ClosedLoop`.
On ``σ ∈ [a, b)`` of each period the command is ``u(t_k + σ) = U ξ_k + Uw w(t_k)``
(:class:`Segment`), which is what the time simulation and the frequency responses between
the samples use.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from ..errors import ModelError, RequestError
from ..ranges import Range, check_number
from .affine import Affine
from .closed_loop import (
    LoopPlant,
    _checked_line,
    _exact_null_space,
    _gain_units,
    check_gains,
    line_map,
)
from .lti import Signal

__all__ = [
    "CONTROLLER_RANGES", "VELOCITY_ESTIMATES", "DigitalController", "Segment", "SampledLoop",
    "period_text", "sample_loop",
]

Array = NDArray[np.float64]
Velocity = Literal["difference", "filtered", "measured"]

VELOCITY_ESTIMATES: tuple[str, ...] = ("difference", "filtered", "measured")
"""How ``Kd`` reads a velocity: backward difference, filtered difference, measured."""

CONTROLLER_RANGES: dict[str, Range] = {
    "Ts": Range(1e-6, 1.0, "s"),
    "compute_delay": Range(0.0, 1.0, "s"),
    "velocity_cutoff": Range(1e-3, 1e8, "rad/s"),
}
"""Accepted sample period (1 µs to 1 s: 1 MHz down to 1 Hz), computation delay (0 to ``Ts``)
and velocity-filter cutoff."""

_SNAP = 1e-9
"""A delay within ``_SNAP · Ts`` of a whole number of samples is that number (rounding in
``τc + T`` must not create a sliver of a period)."""


@dataclass(frozen=True)
class DigitalController:
    """The control law run at sample period ``Ts`` with a zero-order hold on the command.

    Parameters
    ----------
    Ts
        Sample period, s (1e-6 to 1).
    compute_delay
        Time from sampling to the new command reaching the actuator, s (0 to ``Ts``).
    velocity
        ``"difference"`` (backward difference of the sampled position), ``"filtered"`` (that
        difference through a first-order low-pass of ``velocity_cutoff``) or ``"measured"``
        (the device's velocity output, sampled).
    velocity_cutoff
        The filter's cutoff, rad/s (1e-3 to 1e8); only with ``"filtered"``, where it is
        required.

    Raises
    ------
    RequestError
        A value outside its range, or an option that does not go with ``velocity``; ``key``
        names the field (``"controller.Ts"``, ...).
    """

    Ts: float
    compute_delay: float = 0.0
    velocity: Velocity = "difference"
    velocity_cutoff: float | None = None

    def __post_init__(self) -> None:
        Ts = check_number(self.Ts, CONTROLLER_RANGES["Ts"], "controller.Ts")
        tc = check_number(self.compute_delay, CONTROLLER_RANGES["compute_delay"],
                          "controller.compute_delay")
        if tc > Ts:
            raise RequestError(
                f"controller.compute_delay = {tc:g} s is longer than the sample period "
                f"Ts = {Ts:g} s (a command computed from one sample must arrive before the "
                "next is computed: 0 to Ts)", key="controller.compute_delay")
        if self.velocity not in VELOCITY_ESTIMATES:
            raise RequestError(
                f"controller.velocity must be one of {', '.join(VELOCITY_ESTIMATES)}, got "
                f"{self.velocity!r}", key="controller.velocity")
        cutoff = self.velocity_cutoff
        if self.velocity == "filtered":
            if cutoff is None:
                raise RequestError(
                    "controller.velocity = 'filtered' needs velocity_cutoff (rad/s)",
                    key="controller.velocity_cutoff")
            cutoff = check_number(cutoff, CONTROLLER_RANGES["velocity_cutoff"],
                                  "controller.velocity_cutoff")
        elif cutoff is not None:
            raise RequestError(
                f"controller.velocity_cutoff applies to velocity = 'filtered', not "
                f"{self.velocity!r}", key="controller.velocity_cutoff")
        object.__setattr__(self, "Ts", Ts)
        object.__setattr__(self, "compute_delay", tc)
        object.__setattr__(self, "velocity_cutoff", cutoff)

    def at_period(self, Ts: float) -> DigitalController:
        """The same controller at sample period ``Ts`` (s): its computation delay the same
        fraction of the period, its velocity estimate unchanged.

        Raises
        ------
        RequestError
            ``Ts`` outside its range (``key="controller.Ts"``).
        """
        Ts = check_number(Ts, CONTROLLER_RANGES["Ts"], "controller.Ts")
        return replace(self, Ts=Ts, compute_delay=min(self.compute_delay / self.Ts * Ts, Ts))

    @property
    def rate(self) -> float:
        """Sample rate, Hz."""
        return 1.0 / self.Ts

    @property
    def nyquist(self) -> float:
        """Nyquist frequency ``π / Ts``, rad/s."""
        return math.pi / self.Ts

    def samples(self, delay: float) -> tuple[int, float]:
        """``delay`` (s) as ``(m, φ)``: ``m`` whole samples and the fraction ``φ`` (s,
        ``0 <= φ < Ts``), a value within rounding of a whole number of samples snapped to it."""
        q = delay / self.Ts
        m = math.floor(q)
        if q - m > 1.0 - _SNAP:
            m += 1
        phi = delay - m * self.Ts
        if phi < _SNAP * self.Ts:
            phi = 0.0
        return m, phi

    def describe(self) -> str:
        """``"1 kHz (Ts = 1 ms), computation delay 0.5 ms, backward-difference velocity"``."""
        if self.velocity == "filtered":
            vel = f"filtered-difference velocity (cutoff {self.velocity_cutoff:g} rad/s)"
        else:
            vel = {"difference": "backward-difference velocity",
                   "measured": "measured velocity"}[self.velocity]
        return (f"{_hz(self.rate)} (Ts = {_seconds(self.Ts)}), computation delay "
                f"{_seconds(self.compute_delay)}, {vel}")


def period_text(Ts: float, digits: int = 4) -> str:
    """A sample period and its rate in words, ``"Ts = 0.4 ms (2.5 kHz)"`` (``digits``
    significant figures)."""
    def num(x: float, units: tuple[tuple[str, float], ...]) -> str:
        for unit, scale in units:
            if x >= scale:
                return f"{x / scale:.{digits}g} {unit}"
        return f"{x / units[-1][1]:.{digits}g} {units[-1][0]}"

    Ts = float(Ts)
    return (f"Ts = {num(Ts, (('s', 1.0), ('ms', 1e-3), ('µs', 1e-6)))} "
            f"({num(1.0 / Ts, (('MHz', 1e6), ('kHz', 1e3), ('Hz', 1.0)))})")


def _hz(f: float) -> str:
    for unit, scale in (("MHz", 1e6), ("kHz", 1e3)):
        if f >= scale:
            return f"{f / scale:g} {unit}"
    return f"{f:g} Hz"


def _seconds(t: float) -> str:
    if t == 0:
        return "0 s"
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if t >= scale:
            return f"{t / scale:g} {unit}"
    return f"{t:g} s"


@dataclass(frozen=True)
class Segment:
    """One piece ``[start, end)`` of the sample period (s from ``t_k``) on which the held
    command is ``u = U ξ_k + Uw w(t_k)`` (``U``, ``Uw`` affine in the gains)."""

    start: float
    end: float
    U: Affine
    Uw: Affine


@dataclass(frozen=True)
class CommandPart:
    """The part of the command made from one group of samples, and when it arrives.

    Attributes
    ----------
    name
        ``"local"`` (the side's own samples, and undelayed channels) or the channels whose
        samples it carries (``"to_slave"``, ...).
    delay
        From sampling to the actuator, s (``τc``, plus the channel's delay).
    samples, fraction
        ``delay = samples · Ts + fraction``.
    controls
        The commands it drives (indices into the plant's controls).
    """

    name: str
    delay: float
    samples: int
    fraction: float
    controls: tuple[int, ...]


@dataclass(frozen=True)
class SampledLoop:
    """The sampled-data closed loop; see the module docstring.

    Attributes
    ----------
    controller
        The digital controller.
    F, Fw
        ``ξ_{k+1} = F ξ_k + Fw w(t_k) + …``, affine in the gains.
    segments
        The held command on each piece of the period.
    plant
        The continuous plant (``A``, ``Bu``, ``Bw``, ``Cz``, ``Dzu``, ``Dzw``).
    parts
        The command parts with their delays.
    gains
        Nominal gains.
    states
        ``ξ``: the plant's states, then the controller's memory.
    n_plant
        Number of plant states (the first of ``ξ``).
    gain_units
        Gain name -> unit.
    """

    controller: DigitalController
    F: Affine
    Fw: Affine
    segments: tuple[Segment, ...]
    plant: LoopPlant
    parts: tuple[CommandPart, ...]
    gains: Mapping[str, float]
    states: tuple[Signal, ...]
    n_plant: int
    gain_units: Mapping[str, str] = field(default_factory=dict)

    @property
    def Ts(self) -> float:
        """Sample period, s."""
        return self.controller.Ts

    @property
    def inputs(self) -> tuple[Signal, ...]:
        """The exogenous inputs ``w``."""
        return self.plant.inputs

    @property
    def outputs(self) -> tuple[Signal, ...]:
        """The performance outputs ``z``."""
        return self.plant.outputs

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Every gain this loop has, set or not."""
        return tuple(self.F.terms)

    def gain_unit(self, name: str) -> str:
        """The unit of gain ``name``."""
        if name in self.gain_units:
            return self.gain_units[name]
        return self.gain_units.get(f"master.{name}", "")

    def check_gain(self, name: str) -> None:
        """Raise :class:`RequestError` if ``name`` is not a gain of this loop."""
        check_gains({name: 0.0}, self.gain_names)

    def with_gains(self, gains: Mapping[str, float] | None = None, **kw: float) -> SampledLoop:
        """The same loop with some gains changed."""
        new = dict(self.gains)
        new.update(check_gains({**(gains or {}), **kw}, self.gain_names))
        return replace(self, gains=new)

    def transition(self, gains: Mapping[str, float] | None = None) -> Array:
        """``F`` at the given gains (default: nominal), dimensionless.

        Raises
        ------
        RequestError
            An unknown or non-finite gain, or gains that take ``F`` beyond float64's range.
        """
        g = self.gains if gains is None else check_gains(gains, self.gain_names)
        with np.errstate(over="ignore", invalid="ignore"):
            M = self.F.at(g)
        top = float(np.max(np.abs(M), initial=0.0))
        if not math.isfinite(top) or top > 1e100:
            named = {k: v for k, v in g.items() if v}
            key = max(named, key=lambda k: abs(named[k])) if named else None
            raise RequestError(
                f"the gains make the loop's transition matrix reach {top:.3g}: beyond what "
                "float64 can compute its eigenvalues with", key=key)
        return M

    def poles_z(self, gains: Mapping[str, float] | None = None) -> NDArray[np.complex128]:
        """Eigenvalues of ``F`` (the discrete poles), balanced, sorted by modulus."""
        M = self.transition(gains)
        if M.shape[0] == 0:
            return np.zeros(0, complex)
        Mb, _ = sla.matrix_balance(M, permute=False)
        z = np.linalg.eigvals(Mb)
        return z[np.lexsort((z.imag, np.abs(z)))]

    def poles(self, gains: Mapping[str, float] | None = None) -> NDArray[np.complex128]:
        """The discrete poles mapped back to ``s = ln z / Ts`` (rad/s; the principal branch,
        ``|Im s| <= π / Ts``; a pole at ``z = 0`` is ``−inf``), sorted by real part."""
        return to_s(self.poles_z(gains), self.Ts)

    def along(
        self,
        direction: Mapping[str, float],
        *,
        origin: Mapping[str, float] | None = None,
        name: str = "along",
        nominal: float = 0.0,
    ) -> SampledLoop:
        """The loop on the line of gains ``origin + k · direction`` as a loop whose one gain is
        ``k``; as :meth:`~teleop_design.models.ClosedLoop.along`."""
        known = self.gain_names
        base = self.gains if origin is None else _checked_line(origin, known)
        return self.mapped(line_map(base, _checked_line(direction, known), name),
                           {name: float(nominal)})

    def mapped(self, f: Callable[[Affine], Affine], gains: Mapping[str, float]) -> SampledLoop:
        """The loop with ``f`` applied to every affine matrix and nominal ``gains``."""
        return replace(
            self, F=f(self.F), Fw=f(self.Fw),
            segments=tuple(replace(s, U=f(s.U), Uw=f(s.Uw)) for s in self.segments),
            gains=dict(gains), gain_units={},
        )

    def drift_modes(self) -> Array:
        """An orthonormal basis (columns of ``ξ``) of the loop's free drift: the ``r`` with
        ``F r = r`` for every gain (a pole at ``z = 1`` that no gain moves); empty for a loop
        without gains. See :meth:`~teleop_design.models.ClosedLoop.drift_modes`."""
        N = self.F.shape[0]
        if not any(np.any(t) for t in self.F.terms.values()):
            return np.zeros((N, 0))
        M = np.vstack([self.F.const - np.eye(N), *self.F.terms.values()])
        M = M[np.any(M != 0, axis=1)]
        null = _exact_null_space(M)
        if null.shape[1] == 0:
            return np.zeros((N, 0))
        q, _ = np.linalg.qr(null)
        return q

    def describe(self) -> str:
        """The controller, and each command part's delay in samples."""
        out = [self.controller.describe()]
        for p in self.parts:
            if p.name == "local" and p.delay == self.controller.compute_delay:
                continue
            out.append(f"{p.name}: {_seconds(p.delay)} = {p.samples} samples + "
                       f"{_seconds(p.fraction)}")
        return "; ".join(out)


def to_s(z: NDArray[np.complex128], Ts: float) -> NDArray[np.complex128]:
    """Discrete poles ``z`` as ``s = ln z / Ts`` (rad/s), ``z = 0`` as ``−inf``, sorted by real
    part then imaginary part."""
    z = np.asarray(z, complex)
    with np.errstate(divide="ignore"):
        s = np.where(z == 0, complex(-np.inf, 0.0), np.log(np.where(z == 0, 1.0, z)) / Ts)
    return s[np.lexsort((s.imag, s.real))]


def _hold_integrals(A: Array, Bu: Array, lengths: Sequence[float]) -> dict[float, tuple[Array, Array]]:
    """``t -> (e^{A t}, ∫_0^t e^{A σ} dσ Bu)`` for each length, from one augmented
    exponential each (Van Loan)."""
    n, m = Bu.shape
    out: dict[float, tuple[Array, Array]] = {}
    for t in lengths:
        if t in out:
            continue
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * t, Bu * t
        E = sla.expm(M)
        if not np.all(np.isfinite(E)):
            raise RequestError(
                f"the plant grows beyond float64's range within {t:.3g} s (an open-loop pole "
                f"far right of the axis for this sample period)", key="controller.Ts")
        out[t] = (E[:n, :n], E[:n, n:])
    return out


@dataclass
class _Group:
    """One group of samples whose command part arrives together (building state)."""

    name: str
    delay: float
    samples: int
    fraction: float
    C: Array
    Du: Array
    Dw: Array
    ctrl: list[int]
    est: list[tuple[int, int]]
    prev: dict[int, int] = field(default_factory=dict)
    filt: dict[int, int] = field(default_factory=dict)
    hist: list[list[int]] = field(default_factory=list)


def sample_loop(
    plant: LoopPlant,
    controller: DigitalController,
    gains: Mapping[str, float] | None = None,
    velocity_rows: Mapping[int, int] | None = None,
) -> SampledLoop:
    """Close ``plant`` with its control law run by ``controller``; see the module docstring.

    Parameters
    ----------
    plant
        The continuous open loop and its controller structure.
    controller
        The digital controller.
    gains
        Nominal gains (missing ones 0).
    velocity_rows
        Measurement row of a velocity -> the row of the position it is the derivative of (the
        rows ``Kd`` reads that ``"difference"`` and ``"filtered"`` estimate); default the
        plant's own :attr:`~teleop_design.models.LoopPlant.velocity_rows`.

    Raises
    ------
    RequestError
        A bad gain; a velocity estimate whose position is not sampled in the same group.
    """
    if not isinstance(controller, DigitalController):
        raise RequestError(
            f"controller must be a DigitalController, got {type(controller).__name__}",
            key="controller")
    g0 = check_gains(gains or {}, tuple(plant.structure))
    Ts, tc = controller.Ts, controller.compute_delay
    n, m = plant.Bu.shape
    nw = plant.Bw.shape[1]
    ny = plant.Cy.shape[0]
    if velocity_rows is None:
        velocity_rows = plant.velocity_rows
    vel_rows = dict(velocity_rows) if controller.velocity != "measured" else {}
    Ks = plant.structure

    # -- the groups of samples: the undelayed measurements, then each delayed term --------
    raw = [("local", tc, plant.Cy, plant.Dyu, plant.Dyw)]
    for d in plant.Cy_delayed:
        raw.append(("+".join(d.channels) or f"delay {d.tau:g} s", tc + d.tau, d.matrix,
                    np.zeros((ny, m)), np.zeros((ny, nw))))
    groups: list[_Group] = []
    for name, delay, Cg, Dug, Dwg in raw:
        used = np.flatnonzero(np.any(Cg != 0, axis=1) | np.any(Dug != 0, axis=1)
                              | np.any(Dwg != 0, axis=1))
        ctrl = sorted({int(c) for K in Ks.values() for c in np.flatnonzero(
            np.any(K[:, used] != 0, axis=1))})
        if not ctrl:
            continue
        rows = [int(r) for r in used]
        est = [(v, p) for v, p in vel_rows.items() if v in rows]
        for v, p in est:
            if p not in rows:
                raise ModelError(
                    f"the velocity in measurement row {v} is estimated from the position in "
                    f"row {p}, which the {name} samples do not include", key="controller.velocity")
        ms, phi = controller.samples(delay)
        groups.append(_Group(name, delay, ms, phi, Cg, Dug, Dwg, ctrl, est))

    # -- the controller's memory: per group, previous positions, filter states, history ---
    states = list(plant.states)
    offset = n

    def row(i: int) -> str:
        return plant.measurements[i] if i < len(plant.measurements) else f"y{i}"

    for grp in groups:
        grp.prev = {p: offset + i for i, (_, p) in enumerate(grp.est)}
        offset += len(grp.est)
        states += [Signal(f"controller.{grp.name}.{row(p)}[k-1]", "m") for _, p in grp.est]
        if controller.velocity == "filtered":
            grp.filt = {v: offset + i for i, (v, _) in enumerate(grp.est)}
            offset += len(grp.est)
            states += [Signal(f"controller.{grp.name}.{row(v)}[k-1] (filtered)", "m/s")
                       for v, _ in grp.est]
        for j in range(1, grp.samples + 2):  # hist[j-1]: indices of c_{k-j}
            grp.hist.append([offset + i for i in range(len(grp.ctrl))])
            offset += len(grp.ctrl)
            states += [Signal(f"controller.{grp.name}.{plant.controls[c].name}[k-{j}]",
                              plant.controls[c].unit) for c in grp.ctrl]
    N = offset
    names = tuple(Ks)

    def sel(indices: Sequence[int], ctrl: Sequence[int]) -> Array:
        """The m x N matrix putting the memory entries ``indices`` on controls ``ctrl``."""
        S = np.zeros((m, N))
        for i, c in zip(indices, ctrl):
            S[c, i] = 1.0
        return S

    # the command held just before t_k: each group's oldest entry
    u_minus = np.zeros((m, N))
    for grp in groups:
        u_minus += sel(grp.hist[-1], grp.ctrl)

    a = math.exp(-controller.velocity_cutoff * Ts) if controller.velocity == "filtered" else 0.0
    contrib: list[tuple[Affine, Affine]] = []  # c_k of each group on its controls (|ctrl| rows)
    new_rows: list[tuple[list[int], Array, Array]] = []  # constant rows of ξ_{k+1} (prev, filt)
    for grp in groups:
        prev, filt, ctrl, est = grp.prev, grp.filt, grp.ctrl, grp.est
        Y = np.zeros((ny, N))
        Y[:, :n] = grp.C
        Y += grp.Du @ u_minus
        Yw = grp.Dw.copy()
        Yr, Ywr = Y.copy(), Yw.copy()  # raw samples
        for v, p in est:
            e = np.zeros(N)
            e[prev[p]] = 1.0
            dY, dYw = (Yr[p] - e) / Ts, Ywr[p] / Ts
            if filt:
                f = np.zeros(N)
                f[filt[v]] = 1.0
                Y[v], Yw[v] = a * f + (1 - a) * dY, (1 - a) * dYw
            else:
                Y[v], Yw[v] = dY, dYw
            new_rows.append(([prev[p]], Yr[p][None, :], Ywr[p][None, :]))
            if filt:
                new_rows.append(([filt[v]], Y[v][None, :], Yw[v][None, :]))
        c = Affine(np.zeros((len(ctrl), N)), {k: Ks[k][ctrl] @ Y for k in names})
        cw = Affine(np.zeros((len(ctrl), nw)), {k: Ks[k][ctrl] @ Yw for k in names})
        contrib.append((c, cw))

    # -- the held command on each piece of the period --------------------------------------
    canon: list[float] = [0.0]  # fractions within rounding of each other are one cut
    for grp in sorted(groups, key=lambda g: g.fraction):
        near = next((c for c in canon if abs(grp.fraction - c) <= _SNAP * Ts), None)
        if near is None:
            canon.append(grp.fraction)
        else:
            grp.fraction = near
    cuts = sorted(set(canon) | {Ts})
    segments = []
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        U = Affine(np.zeros((m, N)), {k: np.zeros((m, N)) for k in names})
        Uw = Affine(np.zeros((m, nw)), {k: np.zeros((m, nw)) for k in names})
        for grp, (c, cw) in zip(groups, contrib):
            ms, phi, ctrl, hist = grp.samples, grp.fraction, grp.ctrl, grp.hist
            if lo < phi:  # the previous value still holds: c_{k-ms-1}
                U = U + Affine(sel(hist[ms], ctrl))
            elif ms == 0:  # this sample's value: c_k
                P = np.zeros((m, len(ctrl)))
                P[ctrl, range(len(ctrl))] = 1.0
                U = U + c.map(lambda M, P=P: P @ M)
                Uw = Uw + cw.map(lambda M, P=P: P @ M)
            else:
                U = U + Affine(sel(hist[ms - 1], ctrl))
        segments.append(Segment(lo, hi, U, Uw))

    # -- the transition -------------------------------------------------------------------
    ints = _hold_integrals(plant.A, plant.Bu, [Ts] + [Ts - s.end for s in segments]
                           + [s.end - s.start for s in segments])
    Phi = ints[Ts][0]
    F = Affine(np.zeros((N, N)), {k: np.zeros((N, N)) for k in names})
    Fw = Affine(np.zeros((N, nw)), {k: np.zeros((N, nw)) for k in names})
    top = np.zeros((N, N))
    top[:n, :n] = Phi
    F = F + Affine(top)
    for s in segments:
        Gam = ints[Ts - s.end][0] @ ints[s.end - s.start][1]  # n x m
        Pad = np.zeros((N, m))
        Pad[:n] = Gam
        F = F + s.U.map(lambda M, P=Pad: P @ M)
        Fw = Fw + s.Uw.map(lambda M, P=Pad: P @ M)
    for grp, (c, cw) in zip(groups, contrib):
        ctrl, hist = grp.ctrl, grp.hist
        P = np.zeros((N, len(ctrl)))
        P[hist[0], range(len(ctrl))] = 1.0
        F = F + c.map(lambda M, P=P: P @ M)
        Fw = Fw + cw.map(lambda M, P=P: P @ M)
        for j in range(1, len(hist)):
            S = np.zeros((N, N))
            S[hist[j], hist[j - 1]] = 1.0
            F = F + Affine(S)
    for idx, row, roww in new_rows:
        S = np.zeros((N, N))
        S[idx] = row
        Sw = np.zeros((N, nw))
        Sw[idx] = roww
        F = F + Affine(S)
        Fw = Fw + Affine(Sw)
    F = Affine(F.const, {k: v for k, v in F.terms.items()})
    parts = tuple(CommandPart(g.name, g.delay, g.samples, g.fraction, tuple(g.ctrl))
                  for g in groups)
    full = {k: float(g0.get(k, 0.0)) for k in names}
    return SampledLoop(controller, F, Fw, tuple(segments), plant, parts, full, tuple(states), n,
                       _gain_units(plant))
