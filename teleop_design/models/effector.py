"""One effector: amplifier, DC motor, reducer, drive, structure, load and touch load.

The equations are those of ``docs/model.md``, section 1, in SI units::

    tau_amp dV/dt  = u − V                               (only when tau_amp > 0)
    L di/dt        = V − R i − Km G v3
    Md dv3/dt      = Km G i − Bd v3 − F
    F              = K4 (x3 − x5) + B4 (v3 − v5)          (structure force, the force sensor)
    (M5+M6) dv5/dt = F − (B5+B6) v5 − (K5+Ke) x5 + F_ext

with ``Md = Jm G² + M3`` and ``Bd = Bm G²``. The reduced models of the paper's section 3.2
are order 3 (the load held still, ``x5 ≡ 0``) and order 2 (``K4 → ∞`` and ``L = 0``: drive
and load one mass).

Every effector has the inputs ``u`` (amplifier command, V) and ``F_ext`` (force on the
load, N) and the outputs ``x3``, ``v3`` (drive position and velocity, read by the position
sensor), ``F`` (force sensor) and ``x5``, ``v5`` (load position and velocity).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Literal

import numpy as np

from ..errors import ModelError, ParameterError
from ..params import PARAM_INFO, Params
from .lti import Block, Signal

__all__ = ["ORDERS", "effector_plant"]

Order = Literal[5, 3, 2]
ORDERS: tuple[int, ...] = (5, 3, 2)
"""The effector orders of the paper: full (5), slow load (3), rigid structure (2)."""

_INPUTS = (Signal("u", "V"), Signal("F_ext", "N"))
_OUTPUTS = (
    Signal("x3", "m"),
    Signal("v3", "m/s"),
    Signal("F", "N"),
    Signal("x5", "m"),
    Signal("v5", "m/s"),
)


def effector_plant(params: Params, order: int = 5) -> Block:
    """The open-loop effector as a standard state-space block (``E = I``).

    Parameters
    ----------
    params
        Physical parameters (Table 1 names).
    order
        5, 3 or 2 (the paper's full, slow-load and rigid-structure models). The stated
        order is that of the paper's model with ``tau_amp = 0`` and ``L > 0``;
        ``tau_amp > 0`` adds the amplifier state and ``L = 0`` removes the current.

    Returns
    -------
    Block
        States, inputs ``u`` (V) and ``F_ext`` (N), outputs ``x3, v3, F, x5, v5``.

    Raises
    ------
    ModelError
        The order is not 5, 3 or 2.
    ParameterError
        Zero parameters leave the equations improper (for instance a zero drive mass
        with no damping to hold it), or the parameters put the model's coefficients out of
        the range float64 computes with (``[1e-100, 1e100]`` in SI units; for instance
        ``G = 1e-300``, whose ``Jm·G²`` underflows to zero). ``key`` names the parameter.
    """
    key = (params, type(order), order)
    try:
        hit = _PLANTS.get(key)
    except TypeError:  # an unhashable value: built (and refused) below
        key, hit = None, None
    if hit is not None:
        _PLANTS.move_to_end(key)
        return hit
    try:
        with np.errstate(all="ignore"):  # overflow and underflow are refused just below
            block = _build(params, order)
    except OverflowError:
        block = None
    if block is None or not _representable(block, params):
        raise _range_error(params, order)
    if key is not None:
        for a in (block.A, block.B, block.C, block.D, block.E):
            if isinstance(a, np.ndarray):
                a.setflags(write=False)  # shared from here on
        _PLANTS[key] = block
        while len(_PLANTS) > _PLANTS_SIZE:
            _PLANTS.popitem(last=False)
    return block


# The last plants built, by their parameters (a frozen Params, compared by value) and order:
# every closed loop of a design rebuilds both sides' plants (a system validates its devices
# by building them, a loop builds them again, a parameter path at three values of Ke), from
# a handful of parameter sets. A plant is a deterministic function of them, so a remembered
# one is what a new build gives; its arrays are read-only, as it is shared.
_PLANTS_SIZE = 256
_PLANTS: OrderedDict[tuple[object, ...], Block] = OrderedDict()


def _build(params: Params, order: int) -> Block:
    if isinstance(order, bool) or not isinstance(order, int) or order not in ORDERS:
        raise ModelError(
            f"effector order must be one of 5, 3, 2 (the paper's Table 1 models), got {order!r}; "
            "a device of another build is a StateSpaceDevice of its own model", key="order")
    p = params
    kt = p.force_constant
    Md, Bd = p.drive_mass, p.drive_damping
    ML, BL, KL = p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke

    states: list[tuple[str, str, float]] = []  # name, unit, E entry
    rows: list[dict[str, float]] = []  # A row as {state: coeff}, "u"/"F_ext" for B
    outputs: list[dict[str, float]] = []  # C|D row per output
    zero_names: dict[str, str] = {}

    amp = p.tau_amp > 0
    volt = "V" if amp else "u"  # the variable that drives the winding
    if amp:
        states.append(("V", "V", p.tau_amp))
        rows.append({"u": 1.0, "V": -1.0})

    if order in (5, 3):
        states.append(("i", "A", p.L))
        rows.append({volt: 1.0, "i": -p.R, "v3": -kt})
        zero_names["i"] = "L"
        states.append(("x3", "m", 1.0))
        rows.append({"v3": 1.0})
        if order == 5:
            force = {"x3": p.K4, "v3": p.B4, "x5": -p.K4, "v5": -p.B4}
        else:
            force = {"x3": p.K4, "v3": p.B4}
        states.append(("v3", "m/s", Md))
        rows.append(_add({"i": kt, "v3": -Bd}, force, -1.0))
        zero_names["v3"] = "Jm·G² + M3 (Jm and M3)"
        if order == 5:
            states.append(("x5", "m", 1.0))
            rows.append({"v5": 1.0})
            states.append(("v5", "m/s", ML))
            rows.append(_add({"v5": -BL, "x5": -KL, "F_ext": 1.0}, force, 1.0))
            zero_names["v5"] = "M5 + M6 (M5 and M6)"
            load_x, load_v = {"x5": 1.0}, {"v5": 1.0}
        else:
            load_x, load_v = {}, {}
        outputs = [{"x3": 1.0}, {"v3": 1.0}, force, load_x, load_v]
    else:
        # Rigid structure, no inductance: i = (V − kt v)/R, one mass Md + M5 + M6.
        Mt = Md + ML
        Bt = Bd + BL + kt**2 / p.R
        states.append(("x", "m", 1.0))
        rows.append({"v": 1.0})
        states.append(("v", "m/s", Mt))
        accel = {volt: kt / p.R, "v": -Bt, "x": -KL, "F_ext": 1.0}
        rows.append(accel)
        zero_names["v"] = "Jm·G² + M3 + M5 + M6"
        # F = ML dv/dt + BL v + KL x − F_ext, with dv/dt = accel / Mt.
        F = _add({"v": BL, "x": KL, "F_ext": -1.0}, accel, ML / Mt if Mt else 0.0)
        outputs = [{"x": 1.0}, {"v": 1.0}, F, {"x": 1.0}, {"v": 1.0}]

    names = [s[0] for s in states]
    n = len(states)
    E = np.diag([s[2] for s in states])
    A = np.zeros((n, n))
    B = np.zeros((n, 2))
    for r, row in enumerate(rows):
        _fill(row, names, A[r], B[r])
    C = np.zeros((5, n))
    D = np.zeros((5, 2))
    for r, row in enumerate(outputs):
        _fill(row, names, C[r], D[r])
    block = Block(
        E,
        A,
        B,
        C,
        D,
        tuple(Signal(s[0], s[1]) for s in states),
        _INPUTS,
        _OUTPUTS,
    )
    return block.to_standard(zero_names)


_COEFF_MIN, _COEFF_MAX = 1e-100, 1e100
"""Range of the magnitudes of a plant's nonzero coefficients (and of ``Sp``, ``Sf``) that the
analyses compute with: eigenvalue, balancing and port solves multiply and square them, and
outside it products underflow to zero or overflow to infinity in float64."""


def _representable(block: Block, p: Params) -> bool:
    with np.errstate(over="ignore", invalid="ignore"):
        vals = np.concatenate([block.A.ravel(), block.B.ravel(), block.C.ravel(), block.D.ravel(),
                               [p.Sp, p.Sf]])
        mag = np.abs(vals[vals != 0])
    return bool(np.all(np.isfinite(vals)) and np.all((mag >= _COEFF_MIN) & (mag <= _COEFF_MAX)))


def _range_error(params: Params, order: int) -> ParameterError:
    """The error for a plant float64 cannot compute with, naming the parameter at fault.

    The culprit is the parameter whose Table 1 value alone makes the plant representable
    (the first of them, in Table 1 order); if no single one does, the one furthest from its
    Table 1 value in orders of magnitude.
    """
    from ..params import PRESETS

    ref = PRESETS["paper"]
    values = params.as_dict()
    culprit = None
    for name, v in values.items():
        if v == getattr(ref, name):
            continue
        trial = params.replace({name: getattr(ref, name)})
        try:
            with np.errstate(all="ignore"):
                if _representable(_build(trial, order), trial):
                    culprit = name
                    break
        except (ParameterError, OverflowError):
            continue
    if culprit is None:
        def distance(name: str) -> float:
            v, r = values[name], getattr(ref, name)
            return abs(math.log10(max(v, 1e-300) / max(r, 1.0 if r == 0 else r)))
        culprit = max(values, key=distance)
    unit = PARAM_INFO[culprit][0].replace("1", "").strip()
    return ParameterError(
        f"parameter {culprit} = {values[culprit]:.3g}{' ' + unit if unit else ''} takes the model's coefficients out "
        f"of [{_COEFF_MIN:.0e}, {_COEFF_MAX:.0e}] (in SI units), where float64 cannot compute "
        "its roots and responses",
        key=culprit,
    )


_CHECKING = False


def _add(base: dict[str, float], extra: dict[str, float], factor: float) -> dict[str, float]:
    out = dict(base)
    for k, v in extra.items():
        out[k] = out.get(k, 0.0) + factor * v
    return out


def _fill(row: dict[str, float], names: list[str], a_row: np.ndarray, b_row: np.ndarray) -> None:
    for key, value in row.items():
        if key == "u":
            b_row[0] += value
        elif key == "F_ext":
            b_row[1] += value
        else:
            a_row[names.index(key)] += value
