"""Shared fixtures: an independent reference model and independent stability checks.

The reference model is written here directly from the equations of
``docs/model.md`` (section 1 for the effector, section 2 for the teleoperator and its
channels) with python-control (``control.ss``, ``control.interconnect``, ``control.pade``). It
uses nothing of ``teleop_design`` but the field values of a :class:`~teleop_design.params.Params`,
so a test comparing the library against it compares two independent implementations.
(``closed_matrix`` is the exception: it rebuilds the *library's* model at a given value, so
that the eigenvalue checks test the analysis code on the library's own matrices.)

The eigenvalue helpers decide stability with ``numpy.linalg.eigvals`` (LAPACK ``geev``, which
balances) and find crossings by scanning a grid of gains for changes in the number of
right-half-plane poles and bisecting each bracket: a different algorithm from the exact
pencil methods of ``teleop_design.analysis.crossings``.

All quantities are SI: V, A, m, m/s, N, rad/s; gains Kp in V/m, Kf in V/N, Kd in V·s/m.
"""

from __future__ import annotations

import os

# The models are small (at most a few hundred states): BLAS threads only add overhead, and on
# a loaded 2-core machine they make small eigenvalue calls tens of times slower. Set before
# numpy is imported; an explicit setting in the environment wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import SimpleNamespace

import control
import numpy as np
import pytest
from hypothesis import settings

# Property tests draw the same examples on every run and keep no example database: a verdict
# must not depend on which runs came before on this machine (a saved failing example replays
# first) or on a random seed. Tests may lower max_examples, never turn these off.
settings.register_profile("teleop-design", derandomize=True, database=None, deadline=None)
settings.load_profile("teleop-design")

Array = np.ndarray

# --------------------------------------------------------------------------- reference model


def ref_effector(p, order: int = 5, *, k4_port: bool = False) -> control.StateSpace:
    """The open-loop effector of model.md section 1, built by hand.

    Inputs ``u`` (V), ``F_ext`` (N) [and ``w4`` (N)]; outputs ``x3, v3, F, x5, v5``
    [and ``d4 = x3 − x5``]. With ``k4_port`` the structure spring is cut out (K4 = 0) and
    replaced by the input ``w4``, a force pushing the drive (+) and the load (−); closing
    ``w4 = −K4·d4`` restores the spring, so the closed-loop characteristic equation along
    K4 is ``1 + K4·G(s) = 0`` with ``G = d4/w4``.
    """
    kt = p.Km * p.G  # N/A and V·s/m
    Md, Bd = p.Jm * p.G**2 + p.M3, p.Bm * p.G**2
    ML, BL, KL = p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke
    K4 = 0.0 if k4_port else p.K4
    nin = 3 if k4_port else 2
    if order in (5, 3):
        moving_load = order == 5
        names = (["i"] if p.L > 0 else []) + ["x3", "v3"] + (["x5", "v5"] if moving_load else [])
        n = len(names)
        ix = {s: j for j, s in enumerate(names)}
        A = np.zeros((n, n))
        B = np.zeros((n, nin))
        # Structure force F = K4 (x3 − x5) + B4 (v3 − v5), as a row over the states.
        F = np.zeros(n)
        F[ix["x3"]], F[ix["v3"]] = K4, p.B4
        if moving_load:
            F[ix["x5"]], F[ix["v5"]] = -K4, -p.B4
        Fw = np.zeros(nin)
        if k4_port:
            Fw[2] = -1.0  # the spring force on the load side is −w4 (see docstring)
        # Drive: Md dv3/dt = kt i − Bd v3 − F (+ w4 on the drive).
        drive = np.zeros(n)
        drive_u = np.zeros(nin)
        if p.L > 0:
            A[ix["i"], ix["i"]] = -p.R / p.L
            A[ix["i"], ix["v3"]] = -kt / p.L
            B[ix["i"], 0] = 1.0 / p.L
            drive[ix["i"]] = kt
        else:  # i = (u − kt v3) / R
            drive[ix["v3"]] -= kt**2 / p.R
            drive_u[0] = kt / p.R
        drive[ix["v3"]] -= Bd
        drive -= F
        drive_u -= Fw
        A[ix["x3"], ix["v3"]] = 1.0
        A[ix["v3"]] = drive / Md
        B[ix["v3"]] = drive_u / Md
        C = np.zeros((5 + k4_port, n))
        D = np.zeros((5 + k4_port, nin))
        C[0, ix["x3"]], C[1, ix["v3"]] = 1.0, 1.0
        C[2], D[2] = F, Fw
        if moving_load:
            # Load: ML dv5/dt = F − BL v5 − KL x5 + F_ext.
            A[ix["x5"], ix["v5"]] = 1.0
            load = F.copy()
            load[ix["v5"]] -= BL
            load[ix["x5"]] -= KL
            load_u = Fw.copy()
            load_u[1] += 1.0
            A[ix["v5"]] = load / ML
            B[ix["v5"]] = load_u / ML
            C[3, ix["x5"]], C[4, ix["v5"]] = 1.0, 1.0
        if k4_port:
            C[5, ix["x3"]] = 1.0
            if moving_load:
                C[5, ix["x5"]] = -1.0
    elif order == 2:
        # Rigid structure, L = 0: one mass, i = (u − kt v)/R.
        Mt = Md + ML
        Bt = Bd + BL + kt**2 / p.R
        A = np.array([[0.0, 1.0], [-KL / Mt, -Bt / Mt]])
        B = np.array([[0.0, 0.0], [kt / (p.R * Mt), 1.0 / Mt]])
        # F = ML dv/dt + BL v + KL x − F_ext.
        C = np.array([[1.0, 0.0], [0.0, 1.0], ML * A[1] + [KL, BL], [1.0, 0.0], [0.0, 1.0]])
        D = np.zeros((5, 2))
        D[2] = ML * B[1] + [0.0, -1.0]
    else:
        raise ValueError(order)
    inputs = ["u", "F_ext"] + (["w4"] if k4_port else [])
    outputs = ["x3", "v3", "F", "x5", "v5"] + (["d4"] if k4_port else [])
    sys = control.ss(A, B, C, D, inputs=inputs, outputs=outputs)
    if p.tau_amp > 0:
        # tau_amp dV/dt = u − V in front of the winding.
        amp = control.ss(-1 / p.tau_amp, 1 / p.tau_amp, 1.0, 0.0)
        pre = control.append(amp, *([control.ss([], [], [], 1.0)] * (nin - 1)))
        sys = control.series(pre, sys)
        sys = control.ss(sys.A, sys.B, sys.C, sys.D, inputs=inputs, outputs=outputs)
    return sys


def ref_channel(spec: tuple, Sp: float) -> control.StateSpace:
    """A channel of model.md section 2 with inputs ``(x3, v3)`` and outputs ``(x_d, v_d)``.

    ``spec`` is ``("none",)``, ``("lag", T)`` (``T dy/dt = x − y``) or ``("pade", T, n)``
    (python-control's own ``control.pade``). The measured position is ``Sp·x3``; the desired
    velocity is ``dy/dt = C A z + C B Sp x3 + D Sp v3``.
    """
    if spec[0] == "none" or spec[1] == 0:
        return control.ss([], [], [], Sp * np.eye(2))
    if spec[0] == "lag":
        T = spec[1]
        a, b, c, d = np.array([[-1 / T]]), np.array([[1 / T]]), np.array([[1.0]]), np.zeros((1, 1))
    elif spec[0] == "pade":
        num, den = control.pade(spec[1], spec[2])
        s = control.ss(control.tf(num, den))
        a, b, c, d = s.A, s.B, s.C, s.D
    else:
        raise ValueError(spec)
    B = np.hstack([b, np.zeros_like(b)]) * Sp
    C = np.vstack([c, c @ a])
    D = np.array([[d[0, 0], 0.0], [(c @ b)[0, 0], d[0, 0]]]) * Sp
    return control.ss(a, B, C, D)


_Y = ("xd", "vd", "x3", "v3", "F")  # per-side measurements, in this order


def _structure(gain: str, Sp: float, Sf: float) -> Array:
    """Row of ``u = Kp (x_d − Sp x3) + Kd (v_d − Sp v3) − Kf Sf F`` over ``_Y`` for one gain."""
    return np.array({
        "Kp": [1.0, 0.0, -Sp, 0.0, 0.0],
        "Kd": [0.0, 1.0, 0.0, -Sp, 0.0],
        "Kf": [0.0, 0.0, 0.0, 0.0, -Sf],
    }[gain])


def _close(P: control.StateSpace, sides: list[tuple[str, object]], gains: Mapping[str, float],
           brk: tuple[str, str] | None) -> control.StateSpace:
    """Close ``P`` (inputs ``{side}_u`` first, outputs including ``{side}_{xd,vd,x3,v3,F}``)
    with the static law of each side; ``{side}_u`` becomes the injection ``{side}_inj``.

    ``brk = (side, gain)`` leaves that gain out and adds the output ``meas``: the signal the
    gain multiplies. ``control.feedback`` solves the algebraic loop of a feedthrough (the
    second-order effector's force sensor) exactly.
    """
    ins, outs = list(P.input_labels), list(P.output_labels)
    K = np.zeros((len(ins), len(outs)))
    meas = np.zeros(len(outs))
    for side, p in sides:
        r = ins.index(f"{side}_u")
        cols = [outs.index(f"{side}_{y}") for y in _Y]
        for gain in ("Kp", "Kd", "Kf"):
            row = _structure(gain, p.Sp, p.Sf)
            if brk == (side, gain):
                meas[cols] = row
                continue
            K[r, cols] += gains.get(f"{side}.{gain}", 0.0) * row
    cl = control.feedback(P, control.ss([], [], [], K), sign=1)
    C = np.vstack([cl.C, meas @ cl.C])
    D = np.vstack([cl.D, meas @ cl.D])
    return control.ss(
        cl.A, cl.B, C, D,
        inputs=[n.replace("_u", "_inj") if n.endswith("_u") else n for n in ins],
        outputs=outs + ["meas"],
    )


def _side(side: str, p, order: int, k4_port: bool, ext: str) -> control.StateSpace:
    e = ref_effector(p, order, k4_port=k4_port)
    return control.ss(
        e.A, e.B, e.C, e.D,
        inputs=[f"{side}_u", ext] + ([f"{side}_w4"] if k4_port else []),
        outputs=[f"{side}_{n}" for n in ("x3", "v3", "F", "x5", "v5")]
        + ([f"{side}_d4"] if k4_port else []),
        name=f"{side}_plant",
    )


def ref_effector_loop(p, order: int, gains: Mapping[str, float], brk: str | None = None,
                      k4_port: bool = False) -> control.StateSpace:
    """Reference closed-loop effector (gains keyed ``Kp``, ``Kf``, ``Kd``).

    Inputs ``e_inj, F_ext, e_xd, e_vd`` (and ``e_w4``); outputs ``e_x3, e_v3, e_F, e_x5,
    e_v5, e_xd, e_vd`` (and ``e_d4``) and ``meas`` (what the broken gain ``brk`` multiplies).
    """
    e = ref_effector(p, order, k4_port=k4_port)
    n, m = e.nstates, e.ninputs
    # Append the references x_d, v_d as inputs passed straight to outputs.
    P = control.ss(
        e.A, np.hstack([e.B, np.zeros((n, 2))]),
        np.vstack([e.C, np.zeros((2, n))]),
        np.block([[e.D, np.zeros((e.noutputs, 2))], [np.zeros((2, m)), np.eye(2)]]),
        inputs=["e_u", "F_ext"] + (["e_w4"] if k4_port else []) + ["e_xd", "e_vd"],
        outputs=[f"e_{y}" for y in e.output_labels] + ["e_xd", "e_vd"],
    )
    g = {f"e.{k}": v for k, v in gains.items()}
    return _close(P, [("e", p)], g, ("e", brk) if brk else None)


def ref_teleop_loop(master, slave, orders=(5, 5), gains: Mapping[str, float] | None = None,
                    to_slave=("none",), to_master=("none",), brk: str | None = None
                    ) -> control.StateSpace:
    """Reference closed-loop teleoperator (model.md section 2).

    Gains keyed ``master.Kp``, ...; ``brk`` (``"master.Kp"``, ...) cuts that gain out: the loop
    along it is ``1 − g·(meas/inj) = 0`` with ``inj`` that side's ``{m,s}_inj``. Inputs
    ``m_inj, s_inj, F_h, F_e``; outputs include ``m_x5`` (= x_h), ``m_v5``, ``s_x5`` (= x_e),
    ``s_v5``, ``m_x3``, ``s_x3``, ``m_F``, ``s_F`` and ``meas``.
    """
    syslist = [
        _side("m", master, orders[0], False, "F_h"),
        _side("s", slave, orders[1], False, "F_e"),
    ]
    cm = ref_channel(to_slave, master.Sp)
    cs = ref_channel(to_master, slave.Sp)
    syslist.append(control.ss(cm.A, cm.B, cm.C, cm.D, inputs=["m_x3", "m_v3"],
                              outputs=["s_xd", "s_vd"], name="to_slave"))
    syslist.append(control.ss(cs.A, cs.B, cs.C, cs.D, inputs=["s_x3", "s_v3"],
                              outputs=["m_xd", "m_vd"], name="to_master"))
    outs = [f"{s}_{y}" for s in "ms" for y in ("xd", "vd", "x3", "v3", "F", "x5", "v5")]
    ins = ["m_u", "s_u", "F_h", "F_e"]
    P = control.interconnect(syslist, inplist=ins, outlist=outs, inputs=ins, outputs=outs)
    g = {k.replace("master.", "m.").replace("slave.", "s."): v for k, v in (gains or {}).items()}
    b = None
    if brk:
        side, _, gain = brk.partition(".")
        b = ({"master": "m", "slave": "s"}[side], gain)
    return _close(P, [("m", master), ("s", slave)], g, b)


def siso(sys: control.StateSpace, inp: str, out: str, sign: float = 1.0) -> control.StateSpace:
    """The SISO subsystem ``out/inp`` of a named state space, times ``sign``."""
    i = sys.input_labels.index(inp)
    o = sys.output_labels.index(out)
    return control.ss(sys.A, sys.B[:, [i]], sign * sys.C[[o], :], sign * sys.D[[o]][:, [i]])


def gain_margins(L: control.StateSpace, omega_scale: float = 1e3) -> list[tuple[float, float]]:
    """Every ``(gain k > 0, ω)`` with ``1 + k L(jω) = 0``, by python-control's ``stability_margins``.

    Before python-control converts the loop to a transfer function, the loop is expressed in
    the time unit ``1/omega_scale`` s and normalised to ``|c·L(j omega_scale)| = 1``. Neither
    changes the crossings (``k`` is returned divided back by ``c``, ``ω`` in rad/s), but both
    balance the polynomial coefficients python-control works with: unnormalised, its margins
    of the ``x_e/F_e`` loop (|L| ~ 1e-6 m/N) are off by 1e-7 relative, normalised by 1e-11.
    """
    Ls = control.ss(L.A / omega_scale, L.B / omega_scale, L.C, L.D)
    c = 1.0 / abs(complex(Ls(1j)))
    # python-control also evaluates its stability-margin polynomial at spurious roots of
    # huge modulus, which overflows; that margin is not used here, so overflow is let pass.
    with np.errstate(over="ignore"):
        gm, _, _, wpc, _, _ = control.stability_margins(c * Ls, returnall=True)
    return sorted((float(g) * c, float(w) * omega_scale)
                  for g, w in zip(np.atleast_1d(gm), np.atleast_1d(wpc)))


# --------------------------------------------------------------------------- eigenvalue checks


def closed_matrix(system, gains: dict, vary: str, k: float) -> np.ndarray:
    """The library's closed-loop matrix (standard form) with ``vary`` set to ``k``.

    Gains go through ``closed_loop``; parameters through ``Params.replace`` and a rebuilt
    system. ``Kp`` on a teleoperator ties master and slave; a bare parameter name sets both
    sides.
    """
    from teleop_design.models import GAINS, Teleoperator

    side, _, base = vary.rpartition(".")
    tele = isinstance(system, Teleoperator)
    if base in GAINS:
        names = [vary] if (side or not tele) else [f"master.{base}", f"slave.{base}"]
        return system.closed_loop({**gains, **{n: k for n in names}}).realize().A
    if not tele:
        rebuilt = replace(system, params=system.params.replace({base: k}))
    else:
        sides = [side] if side else ["master", "slave"]
        rebuilt = replace(system, **{s: getattr(system, s).replace({base: k}) for s in sides})
    return rebuilt.closed_loop(gains).realize().A


def rhp_count(A: Array) -> int:
    """Number of eigenvalues of ``A`` with positive real part (numpy ``eigvals``)."""
    return int(np.sum(np.linalg.eigvals(A).real > 0))


def spectral_abscissa(A: Array) -> float:
    """Largest real part of the eigenvalues of ``A``, rad/s."""
    return float(np.max(np.linalg.eigvals(A).real))


def bisect(f: Callable[[float], int], a: float, b: float, rtol: float = 1e-12) -> float:
    """Shrink ``[a, b]`` with ``f(a) != f(b)`` to relative width ``rtol``; return its midpoint."""
    fa, fb = f(a), f(b)
    if fa == fb:
        raise ValueError("no bracket")
    while b - a > rtol * max(abs(a), abs(b)):
        m = 0.5 * (a + b)
        if f(m) == fa:
            a = m
        else:
            b = m
    return 0.5 * (a + b)


@dataclass(frozen=True)
class ScanCrossing:
    """A crossing found by the eigenvalue scan: gain and the RHP counts below and above it."""

    gain: float
    before: int
    after: int

    @property
    def direction(self) -> str:
        return "unstable" if self.after > self.before else "stable"


def scan_crossings(matrix: Callable[[float], Array], grid: Array,
                   rtol: float = 1e-12) -> list[ScanCrossing]:
    """Crossings along ``k -> matrix(k)``: RHP-count changes on ``grid``, each bisected to ``rtol``.

    Independent of the library's crossing code: it only evaluates eigenvalues. A pair of
    crossings inside one grid cell would be missed, so grids are chosen fine (hundreds of
    points per decade is not needed; the crossings here are factors of 2 or more apart).
    """
    grid = np.sort(np.asarray(grid, float))
    counts = [rhp_count(matrix(k)) for k in grid]

    def f(k: float) -> int:
        return rhp_count(matrix(k))

    out = []
    for a, b, ca, cb in zip(grid[:-1], grid[1:], counts[:-1], counts[1:]):
        if ca != cb:
            k = bisect(f, a, b, rtol)
            out.append(ScanCrossing(k, ca, cb))
    return out


def pole_error(got: Array, want: Array) -> float:
    """Largest relative distance between two pole sets, matched one to one (Hungarian)."""
    from scipy.optimize import linear_sum_assignment

    got, want = np.asarray(got), np.asarray(want)
    if got.shape != want.shape:
        raise AssertionError(f"{got.size} poles against {want.size}")
    if got.size == 0:
        return 0.0
    dist = np.abs(got[:, None] - want[None, :]) / np.maximum(np.abs(want[None, :]), 1e-300)
    r, c = linear_sum_assignment(dist)
    return float(np.max(dist[r, c]))


def poles_agree(got: Array, A: Array, rtol: float = 1e-10) -> bool:
    """Whether ``got`` are the eigenvalues of ``A`` to within what ``A`` determines.

    Eigenvalue ``i`` of the balanced matrix is determined to ``κ_i·eps·‖A‖`` (``κ_i`` its
    condition number, from the left and right eigenvectors); each matched pole must agree to
    1e3 times that, or to ``rtol`` relative, whichever is larger.
    """
    import scipy.linalg as sla
    from scipy.optimize import linear_sum_assignment

    Ab, _ = sla.matrix_balance(A, permute=False)
    lam, vl, vr = sla.eig(Ab, left=True, right=True)
    kappa = (np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
             / np.abs(np.sum(vl.conj() * vr, axis=0)))
    bound = np.maximum(rtol * np.abs(lam), 1e3 * np.finfo(float).eps * kappa * np.linalg.norm(Ab, 2))
    got = np.asarray(got)
    if got.shape != lam.shape:
        return False
    cost = np.abs(got[:, None] - lam[None, :]) / bound[None, :]
    r, c = linear_sum_assignment(cost)
    return bool(np.all(cost[r, c] <= 1.0))


@pytest.fixture(scope="session")
def ref() -> SimpleNamespace:
    """The reference model and the eigenvalue helpers, as one namespace."""
    return SimpleNamespace(
        effector=ref_effector, channel=ref_channel, effector_loop=ref_effector_loop,
        teleop_loop=ref_teleop_loop, siso=siso, gain_margins=gain_margins,
        rhp_count=rhp_count, spectral_abscissa=spectral_abscissa, bisect=bisect,
        scan_crossings=scan_crossings, pole_error=pole_error, closed_matrix=closed_matrix, poles_agree=poles_agree,
    )
