"""The request of the ``lmi`` method: the loop it designs and its data affine in the variables.

A teleoperator's or effector's pure delays become Padé approximants; the selected transfer
(inputs, outputs, control weight) and the variables (tied targets, force reflection) give
the closed loop's ``(A, B, C, D)`` affine in ``θ``, the variables normalised by their
bounds (``docs/lmi_design.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ...analysis.lmi import OutputSpec
from ...analysis.lmi.loops import port_selection
from ...errors import RequestError
from ...models.affine import Affine
from ...models.channel import Channel
from ...models.closed_loop import ClosedLoop, LoopPlant, close_loop
from ...models.system import Effector, Teleoperator
from ...params import suggest
from ..spec import Variable

__all__ = ["MISMATCH", "Request", "ThetaData", "check_alpha", "control_weights", "prepare",
           "theta_data"]

Array = NDArray[np.float64]

MISMATCH: OutputSpec = {"x_h": 1.0, "x_e": -1.0}
"""The default performance output of a teleoperator: handle minus slave load position (m).

``x_h − x_e`` rather than ``master.x3 − slave.x3``: it is the mismatch between where the
operator's hand is and where the tool is, the motion the task sees, and it is measured at
the same ports as the project's criteria (``docs/model.md`` section 3: the
intersystem stiffness ``F_h/x_h`` counts "everything in the path, the structures included").
The drive mismatch ``x3`` omits the structures' deflection, which no controller removes;
pass ``outputs=[{"master.x3": 1.0, "slave.x3": -1.0}]`` to design for it instead."""



def check_alpha(alpha: float) -> None:
    """A decay rate (1/s): finite and ``>= 0``."""
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not (
        math.isfinite(alpha) and alpha >= 0
    ):
        raise RequestError(f"alpha must be a finite decay rate >= 0 (1/s), got {alpha!r}",
                           key="alpha")


@dataclass(frozen=True)
class Request:
    """A checked request: the loop designed and the transfer selected from it."""

    plant: LoopPlant
    loop: ClosedLoop
    """Closed at the base gains (pure delays replaced by their Padé approximants)."""
    inputs: tuple[str, ...]
    outputs: tuple[OutputSpec, ...]
    cols: list[int]
    """Indices of ``inputs`` among the loop's inputs."""
    W: Array
    """Rows combining the loop's outputs into ``outputs``."""
    unit: str
    gm: GainMap
    rho: Array
    """The control weight, one per control."""
    notes: tuple[str, ...]


def prepare(
    system: Teleoperator | Effector | LoopPlant,
    base_gains: Mapping[str, float],
    variables: Sequence[Variable],
    inputs: Sequence[str] | None,
    outputs: Sequence[OutputSpec] | None,
    force_reflection: float | None,
    control_weight: float | Sequence[float],
    pade_order: int,
) -> Request:
    """The :class:`Request` of :func:`~teleop_design.synthesis.lmi.lmi_design`'s arguments.

    Raises
    ------
    RequestError
        As :func:`~teleop_design.synthesis.lmi.lmi_design` says.
    """
    notes: list[str] = []
    if isinstance(system, LoopPlant):
        plant = system
    elif isinstance(system, (Teleoperator, Effector)):
        system, notes = _rational(system, pade_order)
        plant = system.loop_plant()
    else:
        raise RequestError(f"system must be a Teleoperator, Effector or LoopPlant, got {system!r}")
    if plant.Cy_delayed:
        raise RequestError("the plant has exact delays; the LMI design needs a rational loop")
    for k in base_gains:
        if k not in plant.structure:
            raise RequestError(
                f"unknown gain {k!r}{suggest(k, list(plant.structure))} "
                f"(gains: {', '.join(plant.structure)})"
            )
    loop = close_loop(plant, base_gains)
    if loop.descriptor:
        raise RequestError(
            "the loop has a feedthrough from the controls to the measurements (a second-order "
            "effector's force sensor, or a device whose measured outputs feed through from its "
            "command), so it is not affine in the gains in standard form; the LMI design needs "
            "effectors of order 5 or 3, or devices without that feedthrough"
        )
    if inputs is None or outputs is None:
        if not isinstance(system, Teleoperator):
            raise RequestError("give inputs and outputs: the default objective (F_h to "
                               "x_h − x_e) is a teleoperator's")
        inputs = ("F_h",) if inputs is None else inputs
        outputs = (MISMATCH,) if outputs is None else outputs
    inputs, outputs = tuple(inputs), tuple(outputs)
    _check_variables(variables, loop)
    cols, W = port_selection(loop, inputs, outputs)
    unit = _unit(loop, inputs, outputs)
    gm = _gain_map(loop, base_gains, variables, force_reflection)
    rho = control_weights(control_weight, plant)
    return Request(plant, loop, inputs, outputs, cols, W, unit, gm, rho, tuple(notes))


@dataclass(frozen=True)
class ThetaData:
    """The closed loop's selected ``(A, B, C, D)`` as ``(M_0, [∂M/∂θ_j])`` (SI, unscaled),
    with ``θ_j = (v_j − low_j)/span_j`` and the start ``θ_0`` (the base gains clipped into
    the bounds)."""

    A: tuple[Array, list[Array]]
    B: tuple[Array, list[Array]]
    C: tuple[Array, list[Array]]
    D: tuple[Array, list[Array]]
    low: Array
    span: Array
    th0: Array

    def v_of(self, th: Array) -> Array:
        """The variables' values (gain units) at ``θ``."""
        return self.low + self.span * th

    def at(self, th: Array) -> tuple[Array, Array, Array, Array]:
        """``(A, B, C, D)`` at ``θ``."""
        (At0, Atj), (Bt0, Btj), (Ct0, Ctj), (Dt0, Dtj) = self.A, self.B, self.C, self.D
        return (
            At0 + sum((t * M for t, M in zip(th, Atj)), np.zeros_like(At0)),
            Bt0 + sum((t * M for t, M in zip(th, Btj)), np.zeros_like(Bt0)),
            Ct0 + sum((t * M for t, M in zip(th, Ctj)), np.zeros_like(Ct0)),
            Dt0 + sum((t * M for t, M in zip(th, Dtj)), np.zeros_like(Dt0)),
        )


def theta_data(req: Request, variables: Sequence[Variable], base_gains: Mapping[str, float]
               ) -> ThetaData:
    """The request's transfer affine in ``θ`` (the control weight's rows appended)."""
    loop, gm, cols, W, plant, rho = req.loop, req.gm, req.cols, req.W, req.plant, req.rho
    # Affine data in the variables v, then θ = (v − low)/span.
    low = np.array([v.low for v in variables], float)
    span = np.array([v.high - v.low for v in variables], float)
    raw = {
        "A": _affine_in_v(loop.A, gm, None, None),
        "B": _affine_in_v(loop.B, gm, None, cols),
        "C": _affine_in_v(loop.C, gm, W, None),
        "D": _affine_in_v(loop.D, gm, W, cols),
    }
    if np.any(rho):
        # z_u = ρ u with u = Σ g K (Cy x + Dyw w): rows affine in the gains as well.
        Wu = np.diag(rho)[rho != 0]
        n_x, n_w = plant.A.shape[0], plant.Bw.shape[1]
        Cu = Affine(np.zeros((len(rho), n_x)), {t: K @ plant.Cy for t, K in plant.structure.items()})
        Du = Affine(np.zeros((len(rho), n_w)), {t: K @ plant.Dyw for t, K in plant.structure.items()})
        for key, aff, cc in (("C", Cu, None), ("D", Du, cols)):
            M0, Mj = raw[key]
            U0, Uj = _affine_in_v(aff, gm, Wu, cc)
            raw[key] = (np.vstack([M0, U0]), [np.vstack([a, b]) for a, b in zip(Mj, Uj)])

    def in_theta(key: str) -> tuple[Array, list[Array]]:
        M0, Mj = raw[key]
        M0 = M0 + sum((lo_ * M for lo_, M in zip(low, Mj)), np.zeros_like(M0))
        return M0, [s * M for s, M in zip(span, Mj)]

    v0 = np.array([
        min(max(float(base_gains.get(v.targets[0], v.low)), v.low), v.high) for v in variables
    ])
    th0 = (v0 - low) / span
    return ThetaData(in_theta("A"), in_theta("B"), in_theta("C"), in_theta("D"), low, span, th0)


def _rational(system: object, pade_order: int) -> tuple[object, list[str]]:
    """Replace exact delays of a teleoperator's channels by Padé approximants."""
    notes: list[str] = []
    if not isinstance(system, Teleoperator):
        return system, notes
    chans = {}
    for name in ("to_slave", "to_master"):
        ch: Channel = getattr(system, name)
        total = ch.delay
        if total == 0:
            continue
        if ch.model == "lag":
            raise RequestError(
                f"channel {name}: a lag in series with an exact delay of {ch.extra_delay:g} s "
                "has no single rational channel model; give a 'pade' channel instead"
            )
        base = ch.T if ch.model == "pade" else 0.0
        new = Channel("pade", base + (ch.delay if ch.model != "pade" else ch.extra_delay),
                      ch.order if ch.model == "pade" else pade_order)
        chans[name] = new
        notes.append(
            f"channel {name}: exact delay {total * 1e3:.6g} ms replaced by its [{new.order}/"
            f"{new.order}] Padé approximant (T = {new.T * 1e3:.6g} ms)"
        )
    return (replace(system, **chans) if chans else system), notes


def _check_variables(variables: Sequence[Variable], loop: ClosedLoop) -> None:
    if not variables:
        raise RequestError("the LMI design needs at least one gain to choose (variables)")
    seen: dict[str, str] = {}
    for v in variables:
        if not isinstance(v, Variable):
            raise RequestError(f"variables must be Variable objects, got {v!r}")
        if not (math.isfinite(v.low) and math.isfinite(v.high) and v.low < v.high):
            raise RequestError(
                f"variable {v.name!r} needs finite bounds low < high, got {v.low!r}, {v.high!r}"
            )
        if not v.targets:
            raise RequestError(f"variable {v.name!r} sets no gain")
        for t in v.targets:
            loop.check_gain(t)
            if t in seen:
                raise RequestError(f"variable {v.name!r} sets {t!r}, already set by {seen[t]!r}")
            seen[t] = v.name


def control_weights(weight: float | Sequence[float], plant: LoopPlant) -> Array:
    """``ρ`` per control (output unit per control unit), validated."""
    mu = plant.Bu.shape[1]
    vals = [weight] * mu if isinstance(weight, (int, float)) and not isinstance(weight, bool) \
        else list(weight) if isinstance(weight, (list, tuple, np.ndarray)) else None
    if vals is None or len(vals) != mu or any(
        isinstance(v, bool) or not isinstance(v, (int, float, np.floating))
        or not (math.isfinite(v) and v >= 0) for v in vals
    ):
        names = ", ".join(s.name for s in plant.controls)
        raise RequestError(
            f"control_weight must be a number >= 0 or one per control ({names}), got {weight!r}"
        )
    return np.array(vals, float)


def _unit(loop: ClosedLoop, inputs: Sequence[str], outputs: Sequence[OutputSpec]) -> str:
    first = outputs[0] if isinstance(outputs[0], str) else next(iter(outputs[0]))
    u_out = {s.name: s.unit for s in loop.outputs}[first]
    u_in = {s.name: s.unit for s in loop.inputs}[inputs[0]]
    return f"{u_out}/{u_in}"


@dataclass(frozen=True)
class GainMap:
    """``g = fixed + Σ_j v_j coef_j`` (tied targets, force reflection)."""

    fixed: Mapping[str, float]
    coef: tuple[Mapping[str, float], ...]

    def gains(self, v: Sequence[float]) -> dict[str, float]:
        g = dict(self.fixed)
        for vj, cj in zip(v, self.coef):
            for t, c in cj.items():
                g[t] = g.get(t, 0.0) + c * float(vj)
        return g


def _gain_map(
    loop: ClosedLoop, base: Mapping[str, float], variables: Sequence[Variable],
    force_reflection: float | None,
) -> GainMap:
    fixed = {k: float(base.get(k, 0.0)) for k in loop.gain_names}
    coef: list[dict[str, float]] = []
    for v in variables:
        for t in v.targets:
            fixed[t] = 0.0
        coef.append({t: 1.0 for t in v.targets})
    if force_reflection is not None:
        if isinstance(force_reflection, bool) or not isinstance(force_reflection, (int, float)) \
                or not (math.isfinite(force_reflection) and force_reflection > 0):
            raise RequestError(f"force_reflection must be a positive number, got {force_reflection!r}")
        if "master.Kp" not in fixed or "slave.Kp" not in fixed:
            raise RequestError("force_reflection applies to a teleoperator (master.Kp, slave.Kp)")
        if any("slave.Kp" in v.targets for v in variables):
            raise RequestError("force_reflection ties slave.Kp to master.Kp, so slave.Kp "
                               "cannot also be a variable")
        r = float(force_reflection)
        fixed["slave.Kp"] = r * fixed["master.Kp"]
        for c in coef:
            if "master.Kp" in c:
                c["slave.Kp"] = r * c["master.Kp"]
    return GainMap(fixed, tuple(coef))


def _affine_in_v(aff, gm: GainMap, rows: Array | None, cols: list[int] | None):
    """``(M at v = 0, [∂M/∂v_j])`` of a closed-loop matrix, with an output/input selection."""
    def sel(M: Array) -> Array:
        out = M if rows is None else rows @ M
        return out if cols is None else out[:, cols]

    M0 = sel(aff.at(gm.fixed))
    Mj = []
    for c in gm.coef:
        d = np.zeros_like(aff.const)
        for t, k in c.items():
            if t in aff.terms:
                d = d + k * aff.terms[t]
        Mj.append(sel(d))
    return M0, Mj


