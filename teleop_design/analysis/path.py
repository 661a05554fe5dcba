"""What a locus varies: a gain, a tied pair of gains, or a physical parameter.

A :class:`Path` gives the closed-loop pencil ``(E, A(k))`` for every value ``k`` of the varied
quantity. Where ``A`` is affine in ``k`` with constant ``E`` (every gain, and parameters such as
``K4``, ``B4`` or ``Ke``), the path stores ``A(k) = A0 + k A1`` and the exact methods of
:mod:`teleop_design.analysis.crossings` apply; otherwise (masses, the reducer ratio) the path
rebuilds the model at each value and the roots are followed by continuation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
from numpy.typing import NDArray

from .._args import check_instance, check_mapping
from ..errors import ParameterError, RequestError
from ..models.closed_loop import Affine, ClosedLoop
from ..models.digital import SampledLoop
from ..models.system import GAINS, Effector, System, Teleoperator, as_loop
from ..params import PARAM_INFO, POSITIVE, suggest
from ..ranges import beyond_ranges
from ._dispatch import digital as _digital

__all__ = ["Path", "parameter_loop", "path_along", "vary_names"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Path:
    """The pencil ``(E, A(k))`` along one varied quantity ``k``.

    Attributes
    ----------
    name
        What varies (``"master.Kp"``, ``"slave.Ke"``, …).
    unit
        Its unit.
    nominal
        Its value in the system as given.
    E
        Constant ``E`` (identity unless the loop keeps algebraic variables).
    A0, A1
        ``A(k) = A0 + k A1`` where the path is affine, else ``None``.
    build
        ``k -> (E, A(k))`` for any path (rebuilds the model for a non-affine parameter).
    n_dynamic
        Number of finite poles (differential states).
    lower
        Smallest value a range may start at: ``-inf`` for gains, 0 for parameters, and a
        small positive value for a parameter whose zero would change the model's order.
    """

    name: str
    unit: str
    nominal: float
    E: Array
    A0: Array | None
    A1: Array | None
    build: Callable[[float], Array]
    n_dynamic: int
    lower: float

    @property
    def sampled(self) -> bool:
        """Whether this is a sampled-data loop's path (its matrix a transition ``F``)."""
        return False

    @property
    def affine(self) -> bool:
        """Whether ``A`` is affine in the varied quantity with constant ``E``."""
        return self.A0 is not None

    def matrix(self, k: float) -> Array:
        """``A(k)`` in the path's own form (descriptor if ``E`` is singular)."""
        if self.A0 is not None and self.A1 is not None:
            return self.A0 + k * self.A1
        return self.build(k)

    def standard(self, k: float) -> Array:
        """``A(k)`` reduced to standard form (algebraic variables eliminated)."""
        A = self.matrix(k)
        n = self.n_dynamic
        if n == A.shape[0]:
            return A
        return A[:n, :n] - A[:n, n:] @ np.linalg.solve(A[n:, n:], A[n:, :n])

    def poles(self, k: float) -> NDArray[np.complex128]:
        """Finite closed-loop poles at ``k`` (rad/s), balanced, sorted by real part.

        Where ``A(k)`` leaves float64's range (a ``k`` beyond 1e100 / the largest slope, as
        the interior point of an interval past a crossing at an extreme gain), the poles
        cannot be computed and are NaN: such an interval is never reported stable.
        """
        with np.errstate(over="ignore", invalid="ignore"):
            try:
                A = self.standard(k)
            except np.linalg.LinAlgError:
                A = np.full((self.n_dynamic, self.n_dynamic), np.nan)
        if not np.all(np.isfinite(A)) or np.max(np.abs(A), initial=0.0) > 1e100:
            return np.full(self.n_dynamic, complex(np.nan, np.nan))
        Ab, _ = sla.matrix_balance(A, permute=False)
        w = np.linalg.eigvals(Ab)
        return w[np.lexsort((w.imag, w.real))]


def vary_names(system: System) -> tuple[str, ...]:
    """Every name :func:`path_along` accepts for this system."""
    if isinstance(system, Effector):
        return GAINS + system.device.parameter_names
    own = {s: system.device(s).parameter_names for s in ("master", "slave")}
    sided = tuple(f"{side}.{n}" for side in ("master", "slave") for n in GAINS + own[side])
    both = tuple(n for n in own["master"] if n in own["slave"])
    return sided + GAINS + both


def _parameter_sides(system: System, vary: str) -> tuple[list[str], str]:
    """``(sides, base)`` of a parameter ``vary`` (``""`` the one side of an effector).

    Raises
    ------
    RequestError
        ``vary`` is no parameter of every side it names.
    """
    side, _, base = vary.rpartition(".")
    is_tele = isinstance(system, Teleoperator)
    if (side and not is_tele) or side not in ("", "master", "slave"):
        raise RequestError(f"cannot vary {vary!r} on this system{suggest(vary, vary_names(system))}",
                           key="vary")
    sides = [side] if side else (["master", "slave"] if is_tele else [""])
    for s in sides:
        dev = system.device(s) if is_tele else system.device  # type: ignore[union-attr, operator]
        if base not in dev.parameter_names:
            what = f"the {s} device" if s else "the device"
            raise RequestError(
                f"cannot vary {vary!r}: {what} is {dev.kind} and has no parameter {base!r}"
                f"{suggest(base, dev.parameter_names)} (its parameters: "
                f"{', '.join(dev.parameter_names)})", key="vary")
    return sides, base


def _with_parameter(system: System, sides: list[str], base: str, k: float) -> System:
    """``system`` with parameter ``base`` of ``sides`` at ``k`` (past the ranges: a locus runs
    to infinity)."""
    with beyond_ranges():
        if isinstance(system, Effector):
            return system.with_parameters({base: k})
        for s in sides:
            system = system.with_parameters(s, {base: k})
        return system


def _parameter_value(system: System, sides: list[str], base: str) -> float:
    if isinstance(system, Effector):
        return system.device.parameter(base)
    return system.device(sides[0]).parameter(base)


def path_along(system: System | ClosedLoop | SampledLoop, gains: Mapping[str, float] | None, vary: str) -> Path:
    """The path along ``vary`` with every other gain and parameter as given.

    Parameters
    ----------
    system
        An :class:`Effector` or :class:`Teleoperator`, or a closed loop (then ``vary`` is one
        of its gains, or ``Kp`` for the tied ``master.Kp`` and ``slave.Kp``: a parameter
        needs the system); see :func:`~teleop_design.models.as_loop`.
    gains
        Gain values (a system's missing gains are 0, a loop's keep their nominal values).
    vary
        A gain (``Kp`` for an effector, ``master.Kp`` for a teleoperator; ``Kp`` for a
        teleoperator ties master and slave), or a Table 1 parameter (``K4``; ``slave.Ke``,
        or ``K4`` for both sides of a teleoperator).

    Raises
    ------
    RequestError
        ``vary`` names nothing this system has.
    """
    check_mapping(gains, "gains")
    check_instance(vary, str, "vary", "the name of a gain or a parameter")
    if isinstance(system, SampledLoop) or getattr(system, "digital", False):
        sampled_path = _digital("sampled_path")

        return sampled_path(system, gains, vary)
    if isinstance(system, ClosedLoop):
        return _loop_path(as_loop(system, gains), vary)
    check_instance(system, (Effector, Teleoperator), "system",
                   "an Effector, a Teleoperator or a closed loop")
    loop = system.closed_loop(gains)
    _check_no_delay(loop)
    side, _, base = vary.rpartition(".")
    is_tele = isinstance(system, Teleoperator)
    valid_side = side in (("master", "slave") if is_tele else ()) or side == ""
    if not valid_side or (base not in GAINS and vary not in vary_names(system)
                          and base not in PARAM_INFO):
        raise RequestError(
            f"cannot vary {vary!r}{suggest(vary, vary_names(system))}: name a gain "
            + ("('master.Kp', 'slave.Kf', ...)" if is_tele else "('Kp', 'Kf', 'Kd')")
            + " or a parameter"
            + (" ('slave.Ke', 'K4', ...)" if is_tele else " ('K4', 'M5', ...)")
        )
    if base in GAINS:
        names = [vary] if (side or not is_tele) else [f"master.{base}", f"slave.{base}"]
        return _gain_path(loop, vary, names, system.gain_unit(vary))

    sides, base = _parameter_sides(system, vary)

    def build(k: float) -> Array:
        return _with_parameter(system, sides, base, k).closed_loop(gains).realize().A

    nominal = _parameter_value(system, sides, base)
    try:
        A_nom = build(nominal)
    except ParameterError as exc:  # pragma: no cover - the system was already built
        raise RequestError(str(exc)) from None
    n = A_nom.shape[0]
    A0, A1 = _affine_fit(build, nominal)
    # A parameter that must be positive (R, Km, G, Sp, Sf) may not start at zero.
    lower = 0.0 if base not in POSITIVE else 1e-9 * (nominal if nominal > 0 else 1.0)
    if A0 is None:
        # A parameter whose zero changes the model's order (a mass): stay above zero.
        try:
            keeps_order = build(0.0).shape == A_nom.shape
        except (ParameterError, ValueError):
            keeps_order = False
        if not keeps_order:
            lower = 1e-6 * (nominal if nominal > 0 else 1.0)
    return Path(vary, PARAM_INFO[base][0], nominal, np.eye(n), A0, A1, build, n, lower)


def _check_no_delay(loop: ClosedLoop) -> None:
    if loop.has_delay:
        raise RequestError(
            "this loop has an exact delay: its roots are not those of a matrix pencil; use "
            "teleop_design.analysis.delay for loci and limits under the delay"
        )


def _gain_path(loop: ClosedLoop, vary: str, names: list[str], unit: str) -> Path:
    """The path along the gains ``names`` tied to one value (the others at their nominal)."""
    A1 = sum((loop.A.terms[n] for n in names), np.zeros_like(loop.A.const))
    fixed = dict(loop.gains)
    nominal = fixed[names[0]]
    for n in names:
        fixed[n] = 0.0
    A0 = loop.A.at(fixed)
    return Path(
        vary, unit, nominal, loop.E, A0, A1,
        lambda k: A0 + k * A1, loop.n_dynamic, -np.inf,
    )


def _loop_path(loop: ClosedLoop, vary: str) -> Path:
    """:func:`path_along` a gain of a closed loop (or ``Kp`` etc. for both sides tied)."""
    _check_no_delay(loop)
    known = loop.gain_names
    tied = [f"master.{vary}", f"slave.{vary}"]
    if vary in known:
        names = [vary]
    elif all(n in known for n in tied):
        names = tied
    else:
        raise RequestError(
            f"cannot vary {vary!r}{suggest(vary, known)} on a closed loop: name one of its "
            f"gains ({', '.join(known)}); a parameter is varied on the system",
            key="vary",
        )
    return _gain_path(loop, vary, names, loop.gain_unit(vary))


def _affine_fit(build: Callable[[float], Array], nominal: float) -> tuple[Array | None, Array | None]:
    """``(A0, A1)`` if ``build`` is affine (checked at three points), else ``(None, None)``."""
    h = nominal if nominal > 0 else 1.0
    try:
        Ma, Mb = build(h), build(2 * h)
        if Ma.shape == Mb.shape:
            # Step so that h·A1 is as large as A itself: the difference then loses no digits.
            slope = np.max(np.abs(Mb - Ma)) / h
            if slope > 0:
                h = max(h, np.max(np.abs(Ma)) / slope)
                Ma, Mb = build(h), build(2 * h)
        Mc = build(3 * h)
    except (ParameterError, ValueError):
        return None, None
    if Ma.shape != Mb.shape or Ma.shape != Mc.shape:
        return None, None
    A1 = (Mb - Ma) / h
    scale = max(np.max(np.abs(Ma)), np.max(np.abs(Mc)), 1e-300)
    if np.max(np.abs(Mc - Ma - 2 * h * A1)) > 1e-11 * scale:
        return None, None
    return Ma - h * A1, A1


def parameter_loop(system: System, gains: Mapping[str, float], vary: str) -> ClosedLoop:
    """The closed loop with a physical parameter as one more affine "gain".

    Where a parameter enters the loop affinely and multiplies no gain (the environment's
    ``slave.Ke``, ``B6``, ``K5``, …), the loop is ``A = A_0 + Σ g_i A_i + p A_p``; the returned
    :class:`~teleop_design.models.ClosedLoop` carries ``A_p`` under the name ``vary`` with the
    parameter's value as its nominal, so every gain-based analysis (exact delay limits
    included) applies to it unchanged. Where it multiplies a gain's term (an order-2 side's
    force sensor reads the load's spring, so ``Ke`` scales with ``Kf``), the loop is affine in
    it at fixed gains only: the gains are then folded in at their values, and the returned
    loop has the parameter as its only gain. A descriptor loop (order 2) is handled the same
    way, its algebraic part unchanged by the parameter.

    Raises
    ------
    RequestError
        ``vary`` is not a parameter of the system, does not enter affinely, or changes the
        loop's structure.
    """
    sides, base = _parameter_sides(system, vary)

    def at(k: float) -> ClosedLoop:
        return _with_parameter(system, sides, base, k).closed_loop(gains)

    nominal = _parameter_value(system, sides, base)
    h = nominal if nominal > 0 else 1.0
    try:
        la, lb, lc = at(h), at(2 * h), at(3 * h)
    except (ParameterError, ValueError) as exc:
        raise RequestError(f"cannot vary {vary!r}: {exc}") from None
    if la.E.shape != lb.E.shape or not np.array_equal(la.E, lb.E):
        raise RequestError(f"{vary!r} changes the loop's structure; it cannot be an affine term")
    mats = [(la.A, lb.A)] + [
        (da.matrix, db.matrix) for da, db in zip(la.delayed, lb.delayed)
    ] + [(la.B, lb.B), (la.C, lb.C), (la.D, lb.D)]
    if any(not np.allclose(a.terms[name], b.terms[name], rtol=1e-12, atol=0)
           for a, b in mats for name in a.terms):
        # The parameter multiplies a gain's term (an order-2 side's force sensor reads the
        # load's spring): at the nominal gains the loop is still affine in it, so the gains
        # are frozen at their values and only the parameter varies.
        la, lb, lc = (_frozen(x) for x in (la, lb, lc))

    def slope(a: Affine, b: Affine, c: Affine, what: str) -> tuple[Array, Array]:
        d = (b.const - a.const) / h
        scale = max(float(np.max(np.abs(a.const))), 1e-300)
        if np.max(np.abs(c.const - a.const - 2 * h * d)) > 1e-11 * scale:
            raise RequestError(f"{vary!r} does not enter the loop's {what} affinely")
        return a.const - h * d, d

    def extend(a: Affine, b: Affine, c: Affine, what: str) -> Affine:
        const, d = slope(a, b, c, what)
        return Affine(const, {**a.terms, vary: d})

    if len(la.delayed) != len(lb.delayed):
        raise RequestError(f"{vary!r} changes the loop's delays")
    delayed = tuple(
        replace(da, matrix=extend(da.matrix, db.matrix, dc.matrix, "delayed terms"))
        for da, db, dc in zip(la.delayed, lb.delayed, lc.delayed)
    )
    return replace(
        la,
        A=extend(la.A, lb.A, lc.A, "state matrix"),
        B=extend(la.B, lb.B, lc.B, "input matrix"),
        C=extend(la.C, lb.C, lc.C, "output matrix"),
        D=extend(la.D, lb.D, lc.D, "feedthrough"),
        delayed=delayed,
        gains={**la.gains, vary: float(nominal)},
    )


def _frozen(loop: ClosedLoop) -> ClosedLoop:
    """``loop`` with every gain term folded into the constant at its nominal gains."""
    return loop.mapped(lambda a: Affine(a.at(loop.gains), {}), {})
