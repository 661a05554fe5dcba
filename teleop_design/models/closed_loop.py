"""The closed loop, affine in every gain.

A plant with controls ``u``, exogenous inputs ``w``, measurements ``y`` (some of them
delayed) and performance outputs ``z`` is closed by the static law ``u = K y`` with
``K = Σ g_i K_i``: each gain ``g_i`` multiplies a fixed structure matrix ``K_i``. The result
is kept in the form::

    E dξ/dt = A ξ(t) + Σ_τ A_τ ξ(t − τ) + B w,      z = C ξ + D w

where ``A``, ``A_τ``, ``B``, ``C`` and ``D`` are each ``M_0 + Σ g_i M_i``. Where the
measurements feed through from the controls (the second-order effector's force sensor),
the controls stay in ``ξ`` as algebraic variables (``E`` singular) so the form is still
affine; otherwise ``ξ = x`` and ``E = I``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import RequestError
from ..params import suggest
from ..ranges import GAIN_RANGES, check_number, ranges_checked
from .affine import Affine
from .lti import Signal

__all__ = [
    "Affine", "DelayedTerm", "LoopPlant", "ClosedLoop", "Realized", "close_loop",
    "check_gains",
]

Array = NDArray[np.float64]

COEFFICIENT_MAX = 1e100
"""Largest magnitude a realized loop coefficient may have (1/s, or its units). Beyond it the
eigenvalue and port computations square or multiply coefficients past float64's 1.8e308;
a gain or parameter that takes the loop there is refused, naming the input."""


def check_gains(gains: Mapping[str, float], known: Sequence[str]) -> dict[str, float]:
    """Validate gain values once, for every analysis: known names, finite real numbers.

    Parameters
    ----------
    gains
        Gain name -> value.
    known
        The loop's gain names.

    Returns
    -------
    dict
        The gains as floats.

    Raises
    ------
    RequestError
        ``gains`` is not a mapping, a name is not a gain of the loop (the closest suggested),
        or a value is not a finite real number, or (where ranges are checked, see
        :func:`~teleop_design.ranges.beyond_ranges`) a gain ``Kp``, ``Kf`` or ``Kd`` lies outside
        :data:`~teleop_design.ranges.GAIN_RANGES`; ``key`` names the gain.
    """
    if not isinstance(gains, Mapping):
        raise RequestError(
            f"gains must be a mapping of gain names to values, got {type(gains).__name__}",
            key="gains",
        )
    out: dict[str, float] = {}
    for name, value in gains.items():
        if not isinstance(name, str) or name not in known:
            raise RequestError(
                f"unknown gain {name!r}{suggest(str(name), list(known))} "
                f"(gains: {', '.join(known)})",
                key=str(name),
            )
        rng = GAIN_RANGES.get(name.rpartition(".")[2]) if ranges_checked() else None
        if rng is not None:  # a user's gain: within its physical range
            out[name] = check_number(value, rng, name, what="gain")
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise RequestError(f"gain {name} must be a number, got {value!r}", key=name)
        try:
            v = float(value)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise RequestError(f"gain {name} must be finite, got {value!r}", key=name)
        out[name] = v
    return out


@dataclass(frozen=True)
class DelayedTerm:
    """One delayed term ``A_τ x(t − τ)`` of a loop, with the channels it comes from.

    It unpacks and indexes as the pair ``(tau, matrix)``: ``for tau, M in loop.delayed``.

    Attributes
    ----------
    tau
        The delay, s.
    matrix
        ``A_τ``: an :class:`Affine` in a :class:`ClosedLoop`, an array in a
        :class:`Realized` loop (and the delayed measurement rows ``Cy_τ`` in a
        :class:`LoopPlant`).
    channels
        The channels whose signals it delays (``"to_slave"``, ``"to_master"``; both where
        the two have the same delay and share one term); empty where the term was built
        without this record.
    """

    tau: float
    matrix: Any
    channels: tuple[str, ...] = ()

    def __iter__(self) -> Iterator[Any]:
        return iter((self.tau, self.matrix))

    def __getitem__(self, index: int) -> Any:
        return (self.tau, self.matrix)[index]

    def __len__(self) -> int:
        return 2


def _terms(delayed: Sequence[Any]) -> tuple[DelayedTerm, ...]:
    """``delayed`` as :class:`DelayedTerm` (a plain ``(tau, matrix)`` pair has no channels)."""
    return tuple(
        d if isinstance(d, DelayedTerm) else DelayedTerm(float(d[0]), d[1]) for d in delayed
    )


@dataclass(frozen=True)
class LoopPlant:
    """An open-loop plant ready to be closed by ``u = K y``.

    ``x' = A x + Bu u + Bw w``; ``y = Cy x + Σ_τ Cy_τ x(t − τ) + Dyu u + Dyw w``;
    ``z = Cz x + Dzu u + Dzw w``.
    """

    A: Array
    Bu: Array
    Bw: Array
    Cy: Array
    Dyu: Array
    Dyw: Array
    Cz: Array
    Dzu: Array
    Dzw: Array
    Cy_delayed: tuple[DelayedTerm, ...]
    structure: Mapping[str, Array]
    """Gain name -> ``K_i`` (controls × measurements)."""
    states: tuple[Signal, ...]
    controls: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    velocity_rows: Mapping[int, int] = field(default_factory=dict)
    """Measurement row of a velocity -> row of the position it is the derivative of (what a
    digital controller's velocity estimate differences; :mod:`~teleop_design.models.digital`)."""
    measurements: tuple[str, ...] = ()
    """The name of each measurement row (``"slave.x_d"``: the slave's desired position, the
    master's through the channel), where the builder gives them."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "Cy_delayed", _terms(self.Cy_delayed))


@dataclass(frozen=True)
class Realized:
    """The closed loop at fixed gains, reduced to standard form ``E = I``.

    ``dx/dt = A x(t) + Σ_τ A_τ x(t − τ) + B w``; ``z = C x + D w``.
    """

    A: Array
    B: Array
    C: Array
    D: Array
    delayed: tuple[DelayedTerm, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "delayed", _terms(self.delayed))


@dataclass(frozen=True)
class ClosedLoop:
    """The closed loop, affine in the gains; see the module docstring."""

    E: Array
    A: Affine
    B: Affine
    C: Affine
    D: Affine
    delayed: tuple[DelayedTerm, ...]
    """The delayed terms, each with its delay and the channels it comes from."""
    gains: Mapping[str, float]
    """Nominal gain values, keyed like ``"master.Kp"`` (or ``"Kp"`` for an effector)."""
    states: tuple[Signal, ...]
    inputs: tuple[Signal, ...]
    outputs: tuple[Signal, ...]
    n_dynamic: int
    """Number of differential states (the model order)."""
    gain_units: Mapping[str, str] = field(default_factory=dict)
    """Gain name -> unit (the command's unit per m, N or m/s: ``"V/m"`` for a Table 1 side)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "delayed", _terms(self.delayed))

    def gain_unit(self, name: str) -> str:
        """The unit of gain ``name``; ``Kp`` (both sides tied) takes the master's."""
        if name in self.gain_units:
            return self.gain_units[name]
        tied = f"master.{name}"
        if tied in self.gain_units:
            return self.gain_units[tied]
        per = GAIN_PER.get(name.rpartition(".")[2])
        return "V" + per if per else ""  # a loop built without its controls: Table 1's

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Every gain this loop has, set or not."""
        return tuple(self.A.terms)

    @property
    def descriptor(self) -> bool:
        """Whether ``E`` is singular (controls kept as algebraic variables)."""
        return self.n_dynamic < self.E.shape[0]

    @property
    def has_delay(self) -> bool:
        """Whether any exact delay enters the loop."""
        return bool(self.delayed)

    def drift_modes(self) -> Array:
        """An orthonormal basis (columns, in the realized states) of the loop's *free drift*:
        the states ``r`` with ``(A + Σ_τ A_τ) r = 0`` for every gain (the constant part and each
        gain's term annihilate it; at ``s = 0`` every delay factor is 1), so a pole at ``s = 0``
        that no gain or delay moves. A pair with no spring to ground on either side's port has one: master and
        slave displaced together meet no force. Empty (``n x 0``) when there is none, and for
        a loop without gains.

        The null space is that of the stacked matrices after two-sided equilibration (their
        entries span tens of decades: a Padé channel's reach (1/T)^m), at ``100 n ε``
        (:func:`_exact_null_space`): a drift is exact in the model, its singular value
        rounding.
        """
        n = self.n_dynamic
        if not any(np.any(t) for t in self.A.terms.values()):
            return np.zeros((n, 0))  # no gain: "no gain moves it" says nothing
        # at s = 0 every delay factor is 1: the drift annihilates A + Σ A_τ, term by term
        total = self.A
        for d in self.delayed:
            total = total + d.matrix
        M = np.vstack([total.const, *total.terms.values()])
        M = M[np.any(M != 0, axis=1)]
        null = _exact_null_space(M)
        if null.shape[1] == 0:
            return np.zeros((n, 0))
        # Drift lives in the differential states (an algebraic part would not be a pole).
        if null.shape[0] > n:
            keep = [j for j in range(null.shape[1])
                    if np.all(np.abs(null[n:, j]) <= 1e-12 * np.abs(null[:, j]).max())]
            null = null[:, keep]
            if null.shape[1] == 0:
                return np.zeros((n, 0))
        q, _ = np.linalg.qr(null[:n])
        return q

    def check_gain(self, name: str) -> None:
        """Raise :class:`RequestError` if ``name`` is not a gain of this loop."""
        check_gains({name: 0.0}, tuple(self.A.terms))

    def with_gains(self, gains: Mapping[str, float] | None = None, **kw: float) -> ClosedLoop:
        """The same loop with some gains changed."""
        new = dict(self.gains)
        new.update(check_gains({**(gains or {}), **kw}, tuple(self.A.terms)))
        return replace(self, gains=new)

    def mapped(self, f: Callable[[Affine], Affine], gains: Mapping[str, float]) -> ClosedLoop:
        """The loop with ``f`` applied to every affine matrix (``A``, ``B``, ``C``, ``D`` and
        each delayed term's, which keeps its delay and channels), and nominal ``gains`` (the
        parameters of ``f``'s matrices)."""
        return replace(
            self, A=f(self.A), B=f(self.B), C=f(self.C), D=f(self.D),
            delayed=tuple(replace(d, matrix=f(d.matrix)) for d in self.delayed),
            gains=dict(gains),
        )

    def along(
        self,
        direction: Mapping[str, float],
        *,
        origin: Mapping[str, float] | None = None,
        name: str = "along",
        nominal: float = 0.0,
    ) -> ClosedLoop:
        """The loop on the line of gains ``origin + k · direction``, as a loop whose one gain
        is ``k`` (called ``name``, nominal value ``nominal``).

        Every matrix becomes ``M(origin) + k Σ_i direction_i M_i``: affine in ``k``, so every
        gain analysis (exact crossings, delay limits) applies to the line.

        Parameters
        ----------
        direction
            Gain name -> coefficient (names of this loop; missing gains do not move).
        origin
            The gains at ``k = 0`` (default: the loop's nominal gains; ``{}`` for all zero,
            then ``along(loop.gains, origin={}, nominal=1.0)`` scales every gain at once).
        name, nominal
            The new gain's name and nominal value.

        Raises
        ------
        RequestError
            A name that is not a gain of this loop, or a coefficient that is not a finite
            number (``key`` names it).
        """
        known = tuple(self.A.terms)
        base = self.gains if origin is None else _checked_line(origin, known)
        return self.mapped(line_map(base, _checked_line(direction, known), name),
                           {name: float(nominal)})

    def realize(self, gains: Mapping[str, float] | None = None) -> Realized:
        """Numerical matrices at the given gains (default: nominal), in standard form.

        Raises
        ------
        RequestError
            The algebraic part is singular at these gains (a pole at infinity); an unknown
            or non-finite gain; or gains so large that the loop's coefficients leave the
            range float64 computes with (``key`` names the largest gain).
        """
        g = self.gains if gains is None else check_gains(gains, tuple(self.A.terms))
        with np.errstate(over="ignore", invalid="ignore"):  # refused by _check_range
            A = self.A.at(g)
            B = self.B.at(g)
            C = self.C.at(g)
            D = self.D.at(g)
            dl = [DelayedTerm(d.tau, d.matrix.at(g), d.channels) for d in self.delayed]
        n = self.n_dynamic
        self._check_range(g, [A, B, C, D] + [M for _, M in dl])
        if n == A.shape[0]:
            return Realized(A, B, C, D, tuple(dl))
        A11, A12, A21, A22 = A[:n, :n], A[:n, n:], A[n:, :n], A[n:, n:]
        try:
            S = np.linalg.solve(A22, np.hstack([A21, B[n:]] + [M[n:, :n] for _, M in dl]))
        except np.linalg.LinAlgError:
            raise RequestError(
                "the loop's algebraic part is singular at these gains (a pole at infinity)"
            ) from None
        if not np.all(np.isfinite(S)) or np.linalg.cond(A22) > 1e14:
            raise RequestError(
                "the loop's algebraic part is singular at these gains (a pole at infinity)"
            )
        Sx, Sw = S[:, :n], S[:, n : n + B.shape[1]]
        Sd = [S[:, n + B.shape[1] + k * n : n + B.shape[1] + (k + 1) * n] for k in range(len(dl))]
        out = Realized(
            A11 - A12 @ Sx,
            B[:n] - A12 @ Sw,
            C[:, :n] - C[:, n:] @ Sx,
            D - C[:, n:] @ Sw,
            tuple(DelayedTerm(d.tau, d.matrix[:n, :n] - A12 @ Sdk, d.channels)
                  for d, Sdk in zip(dl, Sd)),
        )
        self._check_range(g, [out.A, out.B, out.C, out.D] + [M for _, M in out.delayed])
        return out

    def _check_range(self, gains: Mapping[str, float], mats: Sequence[Array]) -> None:
        """Refuse coefficients float64 cannot compute with, naming the largest gain."""
        with np.errstate(over="ignore", invalid="ignore"):
            top = max((float(np.max(np.abs(M))) for M in mats if M.size), default=0.0)
        if math.isfinite(top) and top <= COEFFICIENT_MAX:
            return
        named = {k: v for k, v in gains.items() if v}
        key = max(named, key=lambda k: abs(named[k])) if named else None
        what = f"{key} = {named[key]:.3g}" if key else "the parameters"
        raise RequestError(
            f"{what} makes the loop's coefficients reach {top:.3g} (more than "
            f"{COEFFICIENT_MAX:.0e}): beyond what float64 can compute the loop's roots with",
            key=key,
        )

    def to_statespace(self, gains: Mapping[str, float] | None = None):  # -> control.StateSpace
        """The loop as ``control.StateSpace`` (inputs ``w``, outputs ``z``, named).

        python-control does not allow ``.`` in signal names, so ``master.x3`` becomes
        ``master_x3``.

        Raises
        ------
        RequestError
            The loop has an exact delay, which a finite state space cannot hold.
        """
        import control

        if self.has_delay:
            raise RequestError(
                "a loop with an exact delay has no finite state space; use a 'pade' channel"
            )
        r = self.realize(gains)

        def names(signals: tuple[Signal, ...]) -> list[str]:
            return [s.name.replace(".", "_") for s in signals]

        return control.ss(
            r.A, r.B, r.C, r.D,
            states=names(self.states[: self.n_dynamic]),
            inputs=names(self.inputs),
            outputs=names(self.outputs),
        )


def close_loop(plant: LoopPlant, gains: Mapping[str, float]) -> ClosedLoop:
    """Close ``plant`` with ``u = Σ g_i K_i y`` and keep the result affine in the gains.

    Parameters
    ----------
    plant
        The open loop and its controller structure.
    gains
        Nominal gain values; names not in ``plant.structure`` are errors.
    """
    gains = check_gains(gains, tuple(plant.structure))
    n = plant.A.shape[0]
    m = plant.Bu.shape[1]
    Ks = plant.structure
    feedthrough = any(np.any(K @ plant.Dyu) for K in Ks.values())
    # A delayed control in z would make the output equation delayed: keep u algebraic.
    if not feedthrough and not (np.any(plant.Dzu) and plant.Cy_delayed):
        A = Affine(plant.A, {k: plant.Bu @ K @ plant.Cy for k, K in Ks.items()})
        B = Affine(plant.Bw, {k: plant.Bu @ K @ plant.Dyw for k, K in Ks.items()})
        C = Affine(plant.Cz, {k: plant.Dzu @ K @ plant.Cy for k, K in Ks.items()})
        D = Affine(plant.Dzw, {k: plant.Dzu @ K @ plant.Dyw for k, K in Ks.items()})
        delayed = tuple(
            DelayedTerm(d.tau, Affine(np.zeros((n, n)),
                                      {k: plant.Bu @ K @ d.matrix for k, K in Ks.items()}),
                        d.channels)
            for d in plant.Cy_delayed
        )
        E = np.eye(n)
        states = plant.states
    else:
        N = n + m
        E = np.diag(np.r_[np.ones(n), np.zeros(m)])
        A0 = np.block([[plant.A, plant.Bu], [np.zeros((m, n)), -np.eye(m)]])
        A = Affine(
            A0,
            {
                k: np.block([[np.zeros((n, N))], [K @ plant.Cy, K @ plant.Dyu]])
                for k, K in plant.structure.items()
            },
        )
        B = Affine(
            np.vstack([plant.Bw, np.zeros((m, plant.Bw.shape[1]))]),
            {
                k: np.vstack([np.zeros_like(plant.Bw), K @ plant.Dyw])
                for k, K in plant.structure.items()
            },
        )
        C = Affine(np.hstack([plant.Cz, plant.Dzu]), {})
        D = Affine(plant.Dzw, {})
        delayed = tuple(
            DelayedTerm(
                d.tau,
                Affine(
                    np.zeros((N, N)),
                    {
                        k: np.block([[np.zeros((n, N))], [K @ d.matrix, np.zeros((m, m))]])
                        for k, K in plant.structure.items()
                    },
                ),
                d.channels,
            )
            for d in plant.Cy_delayed
        )
        states = plant.states + plant.controls
    full = {k: float(gains.get(k, 0.0)) for k in plant.structure}
    return ClosedLoop(E, A, B, C, D, delayed, full, states, plant.inputs, plant.outputs, n,
                      _gain_units(plant))


GAIN_PER = {"Kp": "/m", "Kf": "/N", "Kd": "·s/m"}
"""What each gain reads, as the unit its command is divided by: a gain's unit is the
command's unit followed by this (``V`` and ``Kp``: ``V/m``)."""


def _exact_null_space(M: Array) -> Array:
    """Columns spanning the vectors ``r`` with ``M r = 0`` exactly in the model: the SVD of the
    Ruiz-equilibrated ``M`` (rows and columns scaled to unit max norm), rank at ``100 n ε``.

    Without the equilibration a [10/10] Padé channel of 1 ms (coefficients over tens of decades)
    shows eight false null directions; with it its smallest singular value is 7e-5 of the
    largest, while a true drift's is rounding (1e-16)."""
    m, n = M.shape
    if m == 0:
        return np.eye(n)
    r_scale, c_scale = np.ones(m), np.ones(n)
    S = np.abs(M)
    for _ in range(30):  # Ruiz: rows and columns to unit max norm
        rows = np.sqrt(np.max(S * c_scale[None, :] * r_scale[:, None], axis=1))
        rows[rows == 0] = 1.0
        r_scale /= rows
        cols = np.sqrt(np.max(S * c_scale[None, :] * r_scale[:, None], axis=0))
        cols[cols == 0] = 1.0
        c_scale /= cols
    Ms = M * r_scale[:, None] * c_scale[None, :]
    _, sv, vt = np.linalg.svd(Ms)
    eps = np.finfo(float).eps
    rank = int(np.sum(sv > 100 * n * eps * (sv[0] if sv.size else 1.0)))
    return vt[rank:].T * c_scale[:, None]


def _gain_units(plant: LoopPlant) -> dict[str, str]:
    """Each gain's unit: the unit of the control its structure row drives, per the measured
    quantity (``V`` and ``Kp`` give ``V/m``)."""
    out = {}
    for k, K in plant.structure.items():
        rows = np.flatnonzero(np.any(K != 0, axis=1))
        per = GAIN_PER.get(k.rpartition(".")[2])
        if rows.size and per:
            out[k] = plant.controls[int(rows[0])].unit + per
    return out


def line_map(base: Mapping[str, float], direction: Mapping[str, float],
             name: str) -> Callable[[Affine], Affine]:
    """The map taking an affine matrix to the line ``base + k · direction`` in its gains, as
    an affine matrix in the one parameter ``name`` (what ``along`` applies to every matrix)."""
    def line(aff: Affine) -> Affine:
        const = aff.at(base)
        term = np.zeros_like(const)
        for gain, coef in direction.items():
            if coef and gain in aff.terms:
                term = term + coef * aff.terms[gain]
        return Affine(const, {name: term})

    return line


def _checked_line(values: Mapping[str, float], known: Sequence[str]) -> dict[str, float]:
    """Gain names of the loop with finite coefficients (a line's origin or direction: not
    gains themselves, so not held to the gains' ranges)."""
    if not isinstance(values, Mapping):
        raise RequestError(
            f"a line of gains must be a mapping of gain names to numbers, got "
            f"{type(values).__name__}", key="direction",
        )
    out: dict[str, float] = {}
    for name, value in values.items():
        check_gains({name: 0.0}, known)  # the name, with the closest one suggested
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise RequestError(f"coefficient of {name} must be a number, got {value!r}", key=name)
        v = float(value)
        if not math.isfinite(v):
            raise RequestError(f"coefficient of {name} must be finite, got {value!r}", key=name)
        out[name] = v
    return out
