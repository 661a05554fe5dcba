"""The nlp method's CasADi program: tracked roots and port systems as variables, their
equations and the stability, smooth and ε constraints (``docs/nlp.md``), and one IPOPT run.

A solver is built once per layout of root slots (:func:`build_solver`) and run with the
tracked roots, scales and bounds as parameters (:func:`run`), so changes of the tracked set
need no rebuild.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..._interrupt import kept_interrupt
from ..spec import SENSE, DesignSpec
from .cases import _Case
from .point import _Root, _State
from .ports import _Port, _port_unknowns, _port_values
from .settings import APART, IPOPT, MARGIN, SLOTS, SMOOTH_BACKOFF
from .variables import _casadi

Array = NDArray[np.float64]
Kind = tuple[str, int, int, str]  # (kind, case index, root index, what)


@dataclass
class _Program:
    """The symbols and constraints of an NLP as they are collected."""

    xs: list[Any] = field(default_factory=list)
    ps: list[Any] = field(default_factory=list)
    g: list[Any] = field(default_factory=list)
    kinds: list[Kind] = field(default_factory=list)

    def add(self, expr: Any, kind: Kind, count: int = 1) -> None:
        self.g.append(expr)
        self.kinds += [kind] * count


def _phi_sym(spec: DesignSpec, t: Any) -> Any:
    import casadi as ca

    out = []
    for k, v in enumerate(spec.variables):
        if v.scale == "log":
            out.append(v.low * ca.exp(t[k] * math.log(v.high / v.low)))
        else:
            out.append(v.low + t[k] * (v.high - v.low))
    return ca.vertcat(*out)


def _residual(E: Any, A: Any, dl: list[tuple[float, Any]], sig: Any, w: Any, vr: Any, vi: Any
              ) -> tuple[Any, Any]:
    """Real and imaginary parts of ``M(s) v``, ``M(s) = s E − A − Σ e^(−sτ) A_τ``."""
    import casadi as ca

    re = sig * ca.mtimes(E, vr) - w * ca.mtimes(E, vi) - ca.mtimes(A, vr)
    im = sig * ca.mtimes(E, vi) + w * ca.mtimes(E, vr) - ca.mtimes(A, vi)
    for tau, D in dl:
        ex = ca.exp(-sig * tau)
        co, si = ex * ca.cos(w * tau), ex * ca.sin(w * tau)
        Dr, Di = ca.mtimes(D, vr), ca.mtimes(D, vi)
        re = re - (co * Dr + si * Di)
        im = im - (co * Di - si * Dr)
    return re, im


def _root_slot(prog: _Program, spec: DesignSpec, case: _Case, ci: int, ri: int,
               mats: tuple[Any, Any, list[tuple[float, Any]]],
               seated: list[tuple[Any, Any, Any]]) -> None:
    """One root slot of a case: ``s = ω_r z`` and ``v`` with ``M(s) v = 0``, ``cᴴ v = 1``
    (a spare slot, ``on = 0``, is held at ``pin``), and its constraints."""
    import casadi as ca

    E, A, dl = mats
    n = case.E.shape[0]
    z = ca.SX.sym(f"z{ci}_{ri}", 2)
    vr = ca.SX.sym(f"vr{ci}_{ri}", n)
    vi = ca.SX.sym(f"vi{ci}_{ri}", n)
    om = ca.SX.sym(f"w{ci}_{ri}")
    cr = ca.SX.sym(f"cr{ci}_{ri}", n)
    cim = ca.SX.sym(f"ci{ci}_{ri}", n)
    on = ca.SX.sym(f"on{ci}_{ri}")  # 1: a tracked root; 0: a spare slot
    pin = ca.SX.sym(f"pin{ci}_{ri}", 2 + 2 * n)  # where a spare slot is held
    prog.xs += [z, vr, vi]
    prog.ps += [om, cr, cim, on, pin]
    sig, w = om * z[0], om * z[1]
    re, im = _residual(E, A, dl, sig, w, vr, vi)
    scale = 1.0 / (om + case.norm)
    off = 1 - on
    prog.g += [on * re * scale + off * (vr - pin[2: 2 + n]),
               on * im * scale + off * (vi - pin[2 + n:]),
               on * (ca.dot(cr, vr) + ca.dot(cim, vi) - 1.0) + off * (z[0] - pin[0]),
               on * (ca.dot(cr, vi) - ca.dot(cim, vr)) + off * (z[1] - pin[1])]
    prog.kinds += [("eq", ci, ri, "")] * (2 * n + 2)
    prog.add(z[0], ("stable", ci, ri, case.constraint_name()))
    if case.abscissa is not None:
        prog.add(z[0] * om, ("abscissa", ci, ri, "spectral_abscissa"))
    if case.damping:
        zeta = float(spec.constraints.min_damping)  # type: ignore[arg-type]
        q = math.sqrt(1.0 - zeta**2)
        prog.g += [z[0] * q + zeta * z[1], z[0] * q - zeta * z[1]]
        prog.kinds += [("damping", ci, ri, "min_damping")] * 2
    # Tracked roots stay apart (and apart from each other's conjugates): a root variable may
    # otherwise slide onto a neighbouring root that meets the constraints and leave the one
    # that does not untracked.
    for rj, (sj, wj, omj) in enumerate(seated):
        mean2 = (0.5 * (om + omj)) ** 2
        prog.g += [((sig - sj) ** 2 + (w - wj) ** 2) / mean2,
                   ((sig - sj) ** 2 + (w + wj) ** 2) / mean2]
        prog.kinds += [("distinct", ci, ri, str(rj))] * 2
    seated.append((sig, w, om))


def _port_unknowns_sym(prog: _Program, port: _Port, pi: int, phi: Any) -> list[Any]:
    """The port system lifted: its unknowns are NLP variables and ``K0 y0 = r``,
    ``K0 y1 = −K1 y0``, ``K0 y2 = −K1 y1 − K2 y0`` equality constraints (each row scaled by
    its size at the start), so IPOPT's factorisation (with pivoting) solves them and the
    objectives are linear in the variables."""
    import casadi as ca

    K0, K1, K2 = _casadi(port.K0, phi), _casadi(port.K1, phi), _casadi(port.K2, phi)
    n1 = port.rhs.size
    ys = [ca.SX.sym(f"y{pi}_{k}", n1) for k in range(3)]
    prog.xs += ys
    rows = ca.DM(port.row_scale)
    prog.g += [rows * (ca.mtimes(K0, ys[0]) - ca.DM(port.rhs)),
               rows * (ca.mtimes(K0, ys[1]) + ca.mtimes(K1, ys[0])),
               rows * (ca.mtimes(K0, ys[2]) + ca.mtimes(K1, ys[1]) + ca.mtimes(K2, ys[0]))]
    prog.kinds += [("eq", -1, -1, "")] * (3 * n1)
    if port.stiffness_K0 is not None and port.stiffness_rhs is not None:
        zs = ca.SX.sym(f"z{pi}", port.stiffness_rhs.size)
        prog.xs.append(zs)
        ys.append(zs)
        prog.add(ca.DM(port.stiffness_row_scale)
                 * (ca.mtimes(_casadi(port.stiffness_K0, phi), zs) - ca.DM(port.stiffness_rhs)),
                 ("eq", -1, -1, ""), port.stiffness_rhs.size)
    return ys


def _port_constraints(prog: _Program, spec: DesignSpec, port: _Port, pi: int, ys: list[Any],
                      smooth_scale: Any) -> None:
    """``max_drag``, ``max_mass`` and the force-reflection limits on one port system."""
    cons = spec.constraints
    series = _port_values(port, ys)
    if cons.max_drag is not None:
        prog.add(series["drag"] * smooth_scale[2 * pi], ("smooth", pi, 0, "max_drag"))
    if cons.max_mass is not None:
        prog.add(series["mass"] * smooth_scale[2 * pi + 1], ("smooth", pi, 1, "max_mass"))
    if len(ys) > 3 and (cons.min_force_reflection is not None
                        or cons.max_force_reflection is not None):
        # ratio = f_env / k_is with f_env = −F_e: linear in the held system's unknowns
        # (k_is > 0 on every design of interest), scaled by k_is at the start
        k = port.stiffness_scale * ys[3][port.index]
        f_env = -port.held_force_scale * ys[3][port.index + 1]
        if cons.min_force_reflection is not None:
            prog.add((f_env - cons.min_force_reflection * k) / port.stiffness_ref,
                     ("ratio", pi, 0, "min_force_reflection"))
        if cons.max_force_reflection is not None:
            prog.add((cons.max_force_reflection * k - f_env) / port.stiffness_ref,
                     ("ratio", pi, 1, "max_force_reflection"))


def build_solver(spec: DesignSpec, cases: list[_Case], ports: dict[str, _Port],
                 layout: tuple[int, ...]) -> tuple[Any, list[Kind], int, list[int]]:
    """The IPOPT solver of the cases with ``layout[i]`` root slots each and the port systems:
    ``(solver, constraint kinds, number of variables, case sizes)``."""
    import casadi as ca

    N = [c.E.shape[0] for c in cases]
    t = ca.SX.sym("t", len(spec.variables))
    phi = _phi_sym(spec, t)
    prog = _Program(xs=[t])
    for ci, (case, count) in enumerate(zip(cases, layout)):
        mats = (ca.DM(case.E), _casadi(case.A, phi),
                [(tau, _casadi(M, phi)) for tau, M in case.delayed])
        seated: list[tuple[Any, Any, Any]] = []
        for ri in range(count):
            _root_slot(prog, spec, case, ci, ri, mats, seated)
    # objectives and smooth constraints
    wts = ca.SX.sym("w", 2)  # objective weights (sign and scale)
    escale = ca.SX.sym("e")  # 1/|reference| of the second objective
    kscale = ca.SX.sym("k")  # 1/|reference| of the first
    smooth_scale = ca.SX.sym("ss", 2 * len(ports))
    prog.ps = [wts, escale, kscale, smooth_scale] + prog.ps
    nominal = spec.scenarios[0].name
    f = 0
    for pi, (name, port) in enumerate(ports.items()):
        ys = _port_unknowns_sym(prog, port, pi, phi)
        if name == nominal:
            series = _port_values(port, ys)
            f = wts[0] * series[spec.objectives[0]] + wts[1] * series[spec.objectives[1]]
            prog.add(series[spec.objectives[1]] * escale, ("eps", -1, -1, ""))
            prog.add(series[spec.objectives[0]] * kscale, ("keep", -1, -1, ""))
        _port_constraints(prog, spec, port, pi, ys, smooth_scale)
    x = ca.vertcat(*prog.xs)
    nlp = {"x": x, "f": f, "g": ca.vertcat(*prog.g), "p": ca.vertcat(*prog.ps)}
    solver = ca.nlpsol("nlp", "ipopt", nlp, IPOPT)
    return solver, prog.kinds, x.shape[0], N


# ---------------------------------------------------------------------------- one run


def _root_start(cases: list[_Case], state: _State, layout: tuple[int, ...]
                ) -> tuple[list[float], list[float], list[list[float]]]:
    """The roots' primal start, their parameters (``ω_r``, ``c``, ``on``, ``pin``) and the
    ``ω_r`` of every slot; spare slots sit at ``z = −1``, ``v = e_1``."""
    x0: list[float] = []
    pr: list[float] = []
    omegas: list[list[float]] = []
    for ci, case in enumerate(cases):
        n = case.E.shape[0]
        count = len(state.roots[ci])
        om_c = []
        for ri in range(layout[ci]):
            if ri < count:
                root = state.roots[ci][ri]
                om = case.omega_r(root.s)
                z, v, on = root.s / om, root.v, 1.0
            else:
                om, z, on = 1.0, complex(-1.0, 0.0), 0.0
                v = np.zeros(n, complex)
                v[0] = 1.0
            c = v / np.vdot(v, v).real
            xv = [z.real, z.imag] + list(v.real) + list(v.imag)
            x0 += xv
            pr += [om] + list(c.real) + list(c.imag) + [on] + xv
            om_c.append(om)
        omegas.append(om_c)
    return x0, pr, omegas


def _objective_params(spec: DesignSpec, ref: dict[str, float], n_ports: int, which: int
                      ) -> tuple[list[float], float, float]:
    """The objective weights and scales, ``(parameters, r0, r1)`` with ``r0, r1`` the
    references (at the start) of the two objectives."""
    j0, j1 = spec.objectives
    s0 = -1.0 if SENSE[j0] == "max" else 1.0
    s1 = -1.0 if SENSE[j1] == "max" else 1.0
    r0 = max(abs(ref[j0]), 1e-12)
    r1 = max(abs(ref[j1]), 1e-12)
    w = [s0 / r0, 0.0] if which == 0 else [0.0, s1 / r1]
    c = spec.constraints
    smooth: list[float] = []
    for _ in range(n_ports):
        smooth += [1.0 / c.max_drag if c.max_drag else 1.0,
                   1.0 / c.max_mass if c.max_mass else 1.0]
    return w + [1.0 / r1, 1.0 / r0] + smooth, r0, r1


def _bound(spec: DesignSpec, kind: str, ci: int, ri: int, omegas: list[list[float]],
           eps: float | None, keep: float | None, refs: tuple[float, float]) -> tuple[float, float]:
    """``(lower, upper)`` bound of one constraint of a tracked slot (not a spare one)."""
    c = spec.constraints
    j0, j1 = spec.objectives
    r0, r1 = refs
    lo, hi = -np.inf, np.inf
    if kind in ("stable", "damping"):
        hi = -MARGIN
    elif kind == "abscissa":
        hi = float(c.spectral_abscissa) - MARGIN * omegas[ci][ri]  # type: ignore[arg-type]
    elif kind == "keep":
        if keep is not None:
            if SENSE[j0] == "max":
                lo = keep / r0
            else:
                hi = keep / r0
    elif kind == "eps":
        if eps is not None:
            if SENSE[j1] == "min":
                hi = eps / r1
            else:
                lo = eps / r1
    elif kind == "smooth":
        hi = 1.0 - SMOOTH_BACKOFF
    elif kind == "ratio":
        lo = SMOOTH_BACKOFF
    elif kind == "distinct":
        lo = APART**2
    return lo, hi


def _bounds(spec: DesignSpec, kinds: list[Kind], counts: list[int], omegas: list[list[float]],
            eps: float | None, keep: float | None, refs: tuple[float, float]
            ) -> tuple[list[float], list[float]]:
    """Bounds of every constraint: equalities at 0, spare slots free."""
    lbg, ubg = [], []
    for kind, ci, ri, what in kinds:
        spare = ci >= 0 and (ri >= counts[ci] or (kind == "distinct" and int(what) >= counts[ci]))
        if kind == "eq":
            lo = hi = 0.0
        elif spare:
            lo, hi = -np.inf, np.inf
        else:
            lo, hi = _bound(spec, kind, ci, ri, omegas, eps, keep, refs)
        lbg.append(lo)
        ubg.append(hi)
    return lbg, ubg


def _read_constraints(kinds: list[Kind], gv: Array, lbg: list[float], ubg: list[float],
                      lam: Array) -> tuple[float, set[str], dict[tuple[int, int], float]]:
    """The largest violation, the constraints found binding, and the largest multiplier of
    each root's equations."""
    lo, hi = np.asarray(lbg, float), np.asarray(ubg, float)
    gv, mu = np.asarray(gv, float), np.abs(np.asarray(lam, float))
    with np.errstate(invalid="ignore"):
        # a NaN value (IPOPT's invalid number) adds no violation
        under = np.where(np.isfinite(lo), lo - gv, 0.0)
        over = np.where(np.isfinite(hi), gv - hi, 0.0)
    viol = float(np.fmax.reduce(np.r_[0.0, under, over]))
    kind = np.array([k[0] for k in kinds])
    whats = [k[3] for k in kinds]
    pull: dict[tuple[int, int], float] = {}
    for j in np.flatnonzero(kind == "eq"):
        key = (kinds[j][1], kinds[j][2])
        pull[key] = max(pull.get(key, 0.0), float(mu[j]))  # max() keeps 0.0 over a NaN
    with np.errstate(invalid="ignore"):
        upper = (np.isin(kind, ("stable", "abscissa", "damping", "smooth")) & (mu > 1e-8)
                 & (np.abs(gv - hi) <= 1e-6 * np.maximum(1.0, np.abs(hi))))
        lower = (kind == "ratio") & (mu > 1e-8) & (np.abs(gv - lo) <= 1e-6)
    active = {whats[j] for j in np.flatnonzero(upper | lower)}
    return viol, active, pull


def _unpack(xs: Array, m: int, N: list[int], layout: tuple[int, ...], counts: list[int],
            omegas: list[list[float]]) -> _State:
    """The state at the solution: ``t`` and the tracked roots (spare slots dropped)."""
    t = np.clip(xs[:m], 0.0, 1.0)
    pos = m
    roots: list[list[_Root]] = []
    for ci, n in enumerate(N):
        rs = []
        for ri in range(layout[ci]):
            om = omegas[ci][ri]
            z = complex(xs[pos], xs[pos + 1])
            v = xs[pos + 2: pos + 2 + n] + 1j * xs[pos + 2 + n: pos + 2 + 2 * n]
            pos += 2 + 2 * n
            if ri >= counts[ci]:
                continue  # a spare slot
            s = om * z
            if s.imag < 0:
                s, v = s.conjugate(), v.conj()
            rs.append(_Root(s, v / max(np.linalg.norm(v), 1e-300)))
        roots.append(rs)
    return _State(t, roots)


def run(form: Any, state: _State, eps: float | None, which: int, keep: float | None
        ) -> dict[str, Any]:
    """One IPOPT run of ``form`` (a ``_Formulation``) from ``state``: ``state`` (the
    solution), ``status``, ``iterations``, ``violation``, ``active``, ``pull``."""
    spec = form.spec
    # Root slots per case: grown when a case needs more (a new solver), spare slots held at
    # fixed values by their parameters (so changes of the tracked set need no rebuild)
    while len(form.capacity) < len(form.cases):
        form.capacity.append(0)
    for ci, roots in enumerate(state.roots):
        if len(roots) > form.capacity[ci]:
            form.capacity[ci] = max(len(roots) + 1, SLOTS)
    layout = tuple(form.capacity)
    solver, kinds, nx, N = form.solver(layout)
    counts = [len(r) for r in state.roots]
    xr, pr, omegas = _root_start(form.cases, state, layout)
    x0 = list(state.t) + xr
    phi = form.phi(state.t)
    for port in form.ports.values():
        for y in _port_unknowns(port, phi):
            x0 += list(y)
    p, r0, r1 = _objective_params(spec, form.objective_values(state.t), len(form.ports), which)
    m = form.m
    lbx = [0.0] * m + [-np.inf] * (nx - m)
    ubx = [1.0] * m + [np.inf] * (nx - m)
    lbg, ubg = _bounds(spec, kinds, counts, omegas, eps, keep, (r0, r1))
    with kept_interrupt():  # CasADi swallows a Ctrl-C that lands inside the solve
        sol = solver(x0=np.array(x0), p=np.array(p + pr), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    stats = solver.stats()
    if stats.get("return_status") == "User_Requested_Stop":
        # CasADi catches Ctrl-C inside IPOPT (its iteration callback returns false, and
        # IPOPT stops "at the user's request"); no callback of ours asks to stop, so this is
        # the interrupt, passed on instead of a solve cut short without notice.
        raise KeyboardInterrupt
    calls = sum(int(stats.get(k, 0)) for k in
                ("n_call_nlp_f", "n_call_nlp_g", "n_call_nlp_grad_f", "n_call_nlp_jac_g",
                 "n_call_nlp_hess_l"))
    form.evaluations += calls * (len(form.cases) + len(form.ports))
    viol, active, pull = _read_constraints(kinds, np.array(sol["g"]).ravel(), lbg, ubg,
                                           np.array(sol["lam_g"]).ravel())
    new = _unpack(np.array(sol["x"]).ravel(), m, N, layout, counts, omegas)
    return {"state": new, "status": stats["return_status"],
            "iterations": int(stats.get("iter_count", 0)), "violation": viol,
            "active": tuple(sorted(active)), "pull": pull}
