"""Performance criteria of ``docs/model.md``, section 3, exact from the state space.

Every criterion is a port response of the closed loop in impedance form (a motion imposed,
the force found; :mod:`teleop_design.analysis.twoport`):

- intersystem stiffness ``k_is = F_h / x_h`` at zero frequency with the slave's load held
  (``x_e ≡ 0``, the holding force ``F_e`` a Lagrange multiplier of the bordered system);
  ``−F_e`` is then the force the slave applies to the rigid environment, and
  ``−F_e / F_h`` the force reflection ratio. The load of an order-3 slave is fixed already,
  and the force it passes on is its structure force ``slave.F``; an order-2 slave is one
  mass, so holding its load holds it all. Structures, drives and any channel states all
  count. For an :class:`Effector` the same is ``F_ext / x5`` with ``x_d = v_d = 0``;
- free-space dynamic stiffness ``Z(s) = F_h / x_h = k_fs + b_fs s + m_fs s² + …`` (slew drag
  ``b_fs``, apparent mass ``m_fs``), the Taylor coefficients at ``s = 0`` from the moments of
  the bordered system, also where ``Z(0) = 0``. The slave's touch load is used as given: free
  space is ``M6 = B6 = Ke = 0`` on the slave (the paper's preset);
- force-reflection bandwidth: where ``|h12(jω)|`` first leaves ``|h12(0)|`` by a factor
  ``√2`` (3.01 dB) either way, bracketed on a grid and refined by Brent's method;
- contact range: the stable intervals of the slave's ``Ke`` (with its ``B6``, ``M6``), exact
  crossings along the path ``slave.Ke`` (of the delay system with a pure-delay channel).

The values are computed whatever the stability of the loop; they describe the operator's
feel only for a stable loop (see :mod:`teleop_design.analysis.margins`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.optimize import brentq

from .._args import check_instance, check_mapping
from .._threads import with_single_blas_thread
from ..errors import RequestError
from ..models.closed_loop import ClosedLoop
from ..models.digital import SampledLoop
from ..models.system import Effector, System, Teleoperator, as_loop
from ._dispatch import digital as _digital
from ._dispatch import is_digital as _is_digital
from .crossings import Crossing, stability_limits
from .path import parameter_loop, path_along
from .twoport import _hybrid_problem, frequency_range, port_problem

__all__ = [
    "NotApplicable",
    "StaticContact",
    "static_contact",
    "intersystem_stiffness",
    "force_reflection_ratio",
    "FreeSpaceImpedance",
    "free_space_impedance",
    "ForceBandwidth",
    "force_bandwidth",
    "ContactRange",
    "contact_range",
    "Criteria",
    "criteria",
]

class NotApplicable(RequestError):
    """A criterion that the system's structure does not define (an order-3 effector's fixed
    load has no stiffness) or that cannot be computed at these gains (a singular port
    problem). :func:`criteria` reports it as not applicable, with this message as the reason,
    and goes on with the others."""


_HALF_POWER = 2.0  # |h12|² leaves |h12(0)|² by this factor: 10 log10 2 = 3.0103 dB


def _kind(loop: ClosedLoop | SampledLoop) -> Literal["teleoperator", "effector"]:
    """The kind of system a loop (continuous or sampled-data) closes, from its inputs."""
    names = {s.name for s in loop.inputs}
    if {"F_h", "F_e"} <= names:
        return "teleoperator"
    if "F_ext" in names:
        return "effector"
    raise RequestError("the loop is neither a teleoperator (F_h, F_e) nor an effector (F_ext)")


def _row_is_zero(loop: ClosedLoop, output: str) -> bool:
    r = loop.realize()
    i = [s.name for s in loop.outputs].index(output)
    return not (np.any(r.C[i]) or np.any(r.D[i]))


# --------------------------------------------------------------------------- statics


@dataclass(frozen=True)
class StaticContact:
    """Zero-frequency behaviour with the slave's load held fixed.

    Attributes
    ----------
    stiffness
        ``F_h / x_h`` (teleoperator: intersystem stiffness ``k_is``) or ``F_ext / x5``
        (effector, ``x_d = v_d = 0``), N/m.
    environment_force
        Force the slave applies to the rigid environment per metre of handle travel, N/m
        (``None`` for an effector).
    force_reflection_ratio
        ``environment_force / stiffness``: force on the environment over the operator's force
        (1; ``None`` for an effector).
    """

    stiffness: float
    environment_force: float | None
    force_reflection_ratio: float | None


@with_single_blas_thread
def static_contact(
    system: System | ClosedLoop, gains: Mapping[str, float] | None = None
) -> StaticContact:
    """Intersystem stiffness and force reflection ratio at zero frequency.

    The DC equations of the closed loop (exact delays at ``e^0 = 1``) are solved with the
    handle displaced, ``x_h = 1`` m, and the slave's load held, ``x_e = 0``, through a
    bordered linear system whose unknowns are the states, ``F_h`` and the holding force
    ``F_e``; ``−F_e`` is the force the slave applies to the environment. For an order-3 slave
    (load fixed by the model) the force passed on is the structure force ``slave.F``.

    Parameters
    ----------
    system
        A :class:`Teleoperator` or :class:`Effector` (or their closed loop).
    gains
        Gain values (missing gains are 0; default for a loop: its own).

    Raises
    ------
    RequestError
        The handle (the master's load, or the effector's load) cannot move (order 3), or the
        static problem is singular.
    """
    if _is_digital(system):  # a digital controller: the sampled-data loop at DC
        return _digital("static_contact")(system, gains)
    loop = as_loop(system, gains)
    if _kind(loop) == "effector":
        if _row_is_zero(loop, "x5"):
            raise NotApplicable("an order-3 effector's load is fixed: it has no static stiffness")
        prob = port_problem(loop, free=("F_ext",), prescribed=("x5",), cases=({"x5": 1.0},))
        k = float(prob.series(1)[0, 0, 0])
        return StaticContact(k, None, None)
    if _row_is_zero(loop, "x_h"):
        raise NotApplicable("an order-3 master's load (the handle) is fixed: F_h cannot move it")
    if _row_is_zero(loop, "x_e"):
        # order-3 slave: the load is held by the model; the slave pushes with its structure
        prob = port_problem(
            loop, free=("F_h",), prescribed=("x_h",), cases=({"x_h": 1.0},), read=("slave.F",)
        )
        k, f_env = (float(v) for v in prob.series(1)[0, :, 0])
    else:
        prob = port_problem(
            loop, free=("F_h", "F_e"), prescribed=("x_h", "x_e"),
            cases=({"x_h": 1.0, "x_e": 0.0},),
        )
        k, f_e = (float(v) for v in prob.series(1)[0, :, 0])
        f_env = -f_e  # F_e acts on the load; the load pushes the environment with −F_e
    ratio = f_env / k if k != 0 else float("nan")
    return StaticContact(k, f_env, ratio)


@with_single_blas_thread
def intersystem_stiffness(
    system: System | ClosedLoop, gains: Mapping[str, float] | None = None
) -> float:
    """``k_is``: ``F_h / x_h`` at zero frequency with the slave's load held, N/m.

    For an :class:`Effector`, its static stiffness at the load ``F_ext / x5``. See
    :func:`static_contact`.
    """
    return static_contact(system, gains).stiffness


@with_single_blas_thread
def force_reflection_ratio(
    system: System | ClosedLoop, gains: Mapping[str, float] | None = None
) -> float:
    """Force the slave applies to a rigid environment over the operator's force, at DC (1).

    The paper's definition (section 4, Figure 7); about ``Kp,slave / Kp,master`` to first
    order. See :func:`static_contact`.

    Raises
    ------
    RequestError
        ``system`` is not a teleoperator.
    """
    sc = static_contact(system, gains)
    if sc.force_reflection_ratio is None:
        raise NotApplicable("the force reflection ratio needs a teleoperator")
    return sc.force_reflection_ratio


# --------------------------------------------------------------------------- free space


@dataclass(frozen=True)
class FreeSpaceImpedance:
    """``Z(s) = F_h / x_h = k_fs + b_fs s + m_fs s² + …`` at ``s = 0``, slave's port free.

    Attributes
    ----------
    stiffness
        ``k_fs``, the residual spring, N/m (0 without a spring to ground).
    drag
        ``b_fs``, the slew drag, N·s/m.
    mass
        ``m_fs``, the apparent inertia, kg.
    coefficients
        All computed Taylor coefficients, ``coefficients[k]`` in N·s^k/m.
    """

    stiffness: float
    drag: float
    mass: float
    coefficients: tuple[float, ...]


@with_single_blas_thread
def free_space_impedance(
    system: System | ClosedLoop, gains: Mapping[str, float] | None = None, terms: int = 3
) -> FreeSpaceImpedance:
    """The operator's dynamic stiffness in free space, expanded at ``s = 0``.

    The handle position is imposed (``x_h = 1``) with ``F_h`` as unknown of the bordered
    system ``[[s I − A(s), −b_h], [c_h, 0]]`` (exact delays through ``e^{−sτ}``), and the Taylor
    coefficients of ``F_h`` follow from the moment recursion with one factorisation of the
    balanced ``K(0)``. ``K(0)`` stays regular where ``Z(0) = 0`` (``K5 = 0`` on both sides),
    so that case needs no special treatment. The slave's touch load is taken as given: the
    free-space value has ``M6 = B6 = Ke = 0`` on the slave. For an :class:`Effector`, the
    same series of ``F_ext / x5`` with ``x_d = v_d = 0``.

    Parameters
    ----------
    system
        A :class:`Teleoperator` or :class:`Effector` (or their closed loop).
    gains
        Gain values.
    terms
        Number of Taylor coefficients, at least 3.

    Raises
    ------
    RequestError
        ``terms < 3``, a fixed handle (order 3), or a singular ``K(0)``.
    """
    if _is_digital(system):  # a digital controller: the fundamental, sampled data
        return _digital("free_space_impedance")(system, gains, terms)
    if isinstance(terms, bool) or not isinstance(terms, int) or terms < 3:
        raise RequestError(f"terms must be an integer of at least 3, got {terms!r}")
    loop = as_loop(system, gains)
    if _kind(loop) == "effector":
        force, motion = "F_ext", "x5"
    else:
        force, motion = "F_h", "x_h"
    if _row_is_zero(loop, motion):
        raise NotApplicable(
            f"the load at the port ({motion}) is fixed (order 3): it has no impedance"
        )
    prob = port_problem(loop, free=(force,), prescribed=(motion,), cases=({motion: 1.0},))
    c = tuple(float(v) for v in prob.series(terms)[:, 0, 0])
    return FreeSpaceImpedance(c[0], c[1], c[2], c)


# --------------------------------------------------------------------------- bandwidth


@dataclass(frozen=True)
class ForceBandwidth:
    """Force-reflection bandwidth: where ``|h12(jω)|`` first leaves ``|h12(0)|`` by 3 dB.

    Attributes
    ----------
    omega
        The frequency, rad/s (``None``: ``h12(0) = 0``, or it stays within 3 dB on the range).
    dc
        ``h12(0)``, force reflected to the clamped handle per force on the environment (1).
    side
        ``"below"`` (``|h12|`` fell to ``|h12(0)|/√2``) or ``"above"`` (rose to ``√2 |h12(0)|``,
        a resonance), ``None`` with ``omega``.
    omega_max
        Top of the searched range, rad/s.
    """

    omega: float | None
    dc: float
    side: Literal["below", "above"] | None
    omega_max: float


@with_single_blas_thread
def force_bandwidth(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    points_per_decade: int = 60,
) -> ForceBandwidth:
    """Where ``|h12(jω)|`` first leaves its zero-frequency value by a factor ``√2``.

    ``h12 = F_h / F_env`` with the master clamped (Hannaford; see
    :mod:`teleop_design.analysis.twoport`). ``|h12(jω)|² / h12(0)²`` is scanned on a log grid
    over :func:`~teleop_design.analysis.twoport.frequency_range`, with the frequencies of the
    clamped system's poles added so a resonant peak is not stepped over; the first interval
    where it leaves ``[1/2, 2]`` is refined by Brent's method on the smooth
    ``log(|h12|² / h12(0)²) − log(target)``.

    Raises
    ------
    RequestError
        Not a teleoperator.
    """
    if _is_digital(system):  # a digital controller: up to the Nyquist frequency
        return _digital("force_bandwidth")(system, gains, points_per_decade=points_per_decade)
    loop = as_loop(system, gains)
    if _kind(loop) != "teleoperator":
        raise NotApplicable("the force-reflection bandwidth needs a teleoperator")
    prob = _hybrid_problem(loop)
    h0 = float(prob.series(1)[0, 0, 1])
    poles = prob.poles()
    lo, hi = frequency_range(loop, extra=poles if poles is not None else ())
    if h0 == 0 or not np.isfinite(h0):
        return ForceBandwidth(None, h0, None, hi)
    count = max(int(np.ceil(points_per_decade * np.log10(hi / lo))), 10)
    grid = list(np.geomspace(lo, hi, count))
    if poles is not None:
        grid += [abs(p.imag) for p in poles if lo < abs(p.imag) < hi]
    w = np.unique(np.asarray(grid, float))

    def ratio(omega: float | np.ndarray) -> np.ndarray:
        h12 = prob.at(1j * np.atleast_1d(omega))[:, 0, 1]
        return np.abs(h12) ** 2 / h0**2

    r = ratio(w)
    out = np.flatnonzero((r <= 1 / _HALF_POWER) | (r >= _HALF_POWER))
    if out.size == 0:
        return ForceBandwidth(None, h0, None, hi)
    i = int(out[0])
    side: Literal["below", "above"] = "below" if r[i] <= 1 / _HALF_POWER else "above"
    if i == 0:
        return ForceBandwidth(float(w[0]), h0, side, hi)
    target = np.log(1 / _HALF_POWER if side == "below" else _HALF_POWER)

    def f(u: float) -> float:
        return float(np.log(ratio(np.exp(u))[0]) - target)

    u = brentq(f, np.log(w[i - 1]), np.log(w[i]), xtol=1e-14, rtol=1e-14)
    return ForceBandwidth(float(np.exp(u)), h0, side, hi)


# --------------------------------------------------------------------------- contact range


@dataclass(frozen=True)
class ContactRange:
    """The environment stiffnesses ``Ke`` (N/m) for which the coupled system is stable.

    Attributes
    ----------
    stable_intervals
        Closed-open ``(low, high)`` intervals of ``Ke >= 0``, N/m (``high = inf``: stable on).
    critical_Ke
        The smallest destabilizing ``Ke``, N/m: 0 if the loop is unstable in free space,
        ``None`` if no ``Ke`` in ``[0, searched_to]`` destabilizes.
    crossings
        The exact crossings along ``Ke``.
    vary
        The varied parameter (``"slave.Ke"``, or ``"Ke"`` for an effector).
    searched_to
        Top of the searched range, N/m: ``inf`` (exact over ``Ke >= 0``) delay-free,
        ``Ke_max`` with a pure-delay channel, or less where the exact-delay roots cannot be
        resolved up to ``Ke_max`` (:func:`~teleop_design.analysis.delay.resolvable_top`).
    """

    stable_intervals: tuple[tuple[float, float], ...]
    critical_Ke: float | None
    crossings: tuple[Crossing, ...]
    vary: str
    searched_to: float


@with_single_blas_thread
def contact_range(
    system: System | ClosedLoop, gains: Mapping[str, float] | None = None, *, Ke_max: float = 1e9,
    roots: Any = None,
) -> ContactRange:
    """Stable intervals of the slave's environment stiffness ``Ke`` (its ``B6``, ``M6`` kept).

    ``A`` is affine in ``Ke`` (it adds to ``K5`` on the slave's load), so the crossings are the
    exact ones of :func:`~teleop_design.analysis.crossings.stability_limits` along
    ``path_along(system, gains, "slave.Ke")``, like a gain's, over ``Ke >= 0``. With a pure
    delay channel they are the exact crossings of the delay system
    (:func:`teleop_design.analysis.delay.delay_limits`) over ``[0, Ke_max]`` N/m. The load of
    an order-3 slave is fixed: ``Ke`` does not enter and the range is all or nothing.

    ``roots``: the loop's rightmost roots at ``gains``
    (:func:`~teleop_design.analysis.delay.delay_spectrum`, the model order of them), where
    the caller has them. Where the system's own ``Ke`` is 0 they are the roots at the
    range's lower end: its stability and the crossing sweep's fine frequencies are read from
    them instead of computed again (the same range). Otherwise they are not used.

    Raises
    ------
    RequestError
        Not an effector or teleoperator, or a bad ``Ke_max``; :class:`NotApplicable` for a
        :class:`ClosedLoop` (the analyses' other input form: ``Ke`` enters the plant, so the
        range needs the system).
    """
    if isinstance(system, ClosedLoop):
        raise NotApplicable(
            "the contact range needs the system, not its closed loop: Ke enters the plant"
        )
    if not isinstance(system, (Teleoperator, Effector)):
        raise RequestError("contact_range needs an Effector or a Teleoperator")
    if system.digital:
        contact_range_sampled = _digital("contact_range_sampled")

        return contact_range_sampled(system, gains, Ke_max=Ke_max)
    vary = "slave.Ke" if isinstance(system, Teleoperator) else "Ke"
    loop = system.closed_loop(gains)
    if loop.has_delay:
        if not (isinstance(Ke_max, (int, float)) and np.isfinite(Ke_max) and Ke_max > 0):
            raise RequestError(f"Ke_max must be a positive finite stiffness (N/m), got {Ke_max!r}")
        from .delay import delay_limits, resolvable_top

        ploop = parameter_loop(system, gains or {}, vary)
        # the exact-delay roots resolve only to a stated limit (R·τ ≤ 128): search to it
        top = resolvable_top(ploop, vary, 0.0, float(Ke_max))
        if top is None:
            raise NotApplicable(
                "the exact delay is too long for the loop's rates at every Ke: the contact "
                "range cannot be searched"
            )
        known = roots0 = None
        if roots is not None and ploop.gains.get(vary) == 0.0:
            # the system's own loop is the free one (Ke = 0): its certified roots decide the
            # first interval and place the sweep's fine frequencies
            known = (0.0, bool(roots.spectral_abscissa < 0))
            roots0 = roots.roots
        lim = delay_limits(ploop, vary, 0.0, top, known=known, roots0=roots0)
    else:
        top = np.inf
        lim = stability_limits(path_along(system, gains or {}, vary), 0.0, np.inf)
    iv = tuple((float(a), float(b)) for a, b in lim.stable_intervals)
    if not iv or iv[0][0] > 0:
        critical: float | None = 0.0
    else:
        critical = None if iv[0][1] >= top else iv[0][1]
    return ContactRange(iv, critical, lim.crossings, vary, top)


# --------------------------------------------------------------------------- all of them


@dataclass(frozen=True)
class Criteria:
    """The performance criteria of one design (SI units).

    A criterion the system does not define, or that cannot be computed at these gains, is
    ``None`` with its reason in ``not_applicable``; the others are still computed.

    Attributes
    ----------
    intersystem_stiffness
        ``k_is``, N/m (``None``: not applicable).
    free_space
        The free-space impedance series (``None``: not applicable).
    force_reflection_ratio
        1 (``None`` for an effector, or not applicable).
    force_bandwidth
        rad/s (``None`` for an effector, or where undefined; see :class:`ForceBandwidth`).
    critical_Ke
        Smallest destabilizing environment stiffness, N/m (``None``: none up to
        ``critical_Ke_searched_to``, or not applicable).
    critical_Ke_searched_to
        How far ``Ke`` was searched, N/m (:attr:`ContactRange.searched_to`): ``inf`` where the
        search is exact over ``Ke >= 0`` (then ``critical_Ke = None`` means no ``Ke``
        destabilizes), finite under an exact delay; ``None`` where not applicable.
    not_applicable
        Criterion name (a key of :meth:`as_dict`) -> why it is not applicable.
    """

    intersystem_stiffness: float | None
    free_space: FreeSpaceImpedance | None
    force_reflection_ratio: float | None
    force_bandwidth: float | None
    critical_Ke: float | None
    not_applicable: Mapping[str, str] = field(default_factory=dict)
    critical_Ke_searched_to: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """The ``"metrics"`` object of ``analyze --json`` (``None`` is JSON ``null``).

        ``"not_applicable"`` maps each criterion that could not be computed to the reason;
        ``"critical_Ke"`` is ``{"value", "searched_to"}`` (``searched_to`` ``null``: exact over
        ``Ke >= 0``, so a ``null`` value is "no Ke destabilizes"; a number: none found up to
        it).
        """
        fs = self.free_space
        return {
            "intersystem_stiffness": self.intersystem_stiffness,
            "free_space": {
                "stiffness": fs.stiffness if fs else None,
                "drag": fs.drag if fs else None,
                "mass": fs.mass if fs else None,
            },
            "force_reflection_ratio": self.force_reflection_ratio,
            "force_bandwidth": self.force_bandwidth,
            "critical_Ke": {
                "value": self.critical_Ke,
                "searched_to": (None if self.critical_Ke_searched_to is None
                                or math.isinf(self.critical_Ke_searched_to)
                                else self.critical_Ke_searched_to),
            },
            "not_applicable": dict(self.not_applicable),
        }


@with_single_blas_thread
def criteria(system: System | ClosedLoop, gains: Mapping[str, float] | None = None) -> Criteria:
    """Every criterion of ``docs/model.md``, section 3, except the margins.

    A criterion that raises :class:`NotApplicable` (the structure does not define it, or its
    port problem is singular at these gains) is ``None`` with the reason in
    ``not_applicable``; the others are computed as usual.

    ``system`` is a :class:`System` at ``gains`` or a :class:`ClosedLoop` (``gains`` on top
    of its own; its contact range is not applicable: ``Ke`` enters the plant).

    Raises
    ------
    RequestError
        Bad input (an unknown or non-finite gain, ``key`` naming it).
    """
    check_instance(system, (Effector, Teleoperator, ClosedLoop, SampledLoop), "system",
                   "an Effector, a Teleoperator, a ClosedLoop or a SampledLoop")
    check_mapping(gains, "gains")
    if _is_digital(system):  # a digital controller: the sampled-data criteria
        teleop = _digital("kind")(system, gains) == "teleoperator"
    else:
        loop = as_loop(system, gains)  # bad gains are errors, not inapplicable criteria
        teleop = _kind(loop) == "teleoperator"
    skipped: dict[str, str] = {}

    def attempt(names: tuple[str, ...], compute: Any) -> Any:
        try:
            return compute()
        except RequestError as exc:
            if exc.key is not None and not isinstance(exc, NotApplicable):
                raise
            for name in names:
                skipped[name] = str(exc)
            return None

    sc = attempt(("intersystem_stiffness", "force_reflection_ratio"),
                 lambda: static_contact(system, gains))
    fs = attempt(("free_space",), lambda: free_space_impedance(system, gains))
    bw = None
    if teleop:
        fb = attempt(("force_bandwidth",), lambda: force_bandwidth(system, gains))
        bw = fb.omega if fb is not None else None
    cr = attempt(("critical_Ke",), lambda: contact_range(system, gains))
    if not teleop:
        skipped.pop("force_reflection_ratio", None)  # an effector has none at all
    return Criteria(
        sc.stiffness if sc else None,
        fs,
        sc.force_reflection_ratio if sc else None,
        bw,
        cr.critical_Ke if cr else None,
        skipped,
        cr.searched_to if cr else None,
    )
