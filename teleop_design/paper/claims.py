"""The paper's qualitative statements, each checked against the computed model (a :class:`Claim`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from ..analysis.crossings import crossings
from ..analysis.path import path_along
from ..analysis.poles import damping
from ..models.system import Effector, Teleoperator
from ..params import Params
from ..problem_file import Problem
from .lag import _with_lag
from .locus import (
    _band_branches,
    _band_poles,
    _closest_zero,
    _effector_poles,
    _first_unstable,
    _locus_request,
    _teleoperator,
    band_crossing,
    triad_separation,
    triads,
)
from .results import (
    _COINCIDE,
    _JITTER_SHIFT_MAX,
    ACTUATOR_LOAD_BAND,
    JITTER_BAND,
    LAG_COMPARISON_GAINS,
    Claim,
    FigureLocus,
    Measure,
    Verdict,
)


def _softening(key: str, section: str, fl: FigureLocus, statement: str, *,
               damping_claimed: bool, jitter_claimed: bool, free_handle: bool = False) -> Claim:
    """Softening along a force-gain locus.

    The actuator/load branch (started in the band) must shrink in ``|s|`` monotonically up to
    the first crossing (or the end of the locus). Where the paper also says the poles become
    less damped, both readings are checked: the decay rate ``−Re s`` and the damping ratio.
    Where it says the actuator/structure poles go unstable, their crossing must be the first.
    With ``free_handle`` the branch must end (within 1 %) on the poles of the master's bare
    load, ``(M5 + M6) s² + (B5 + B6) s + (K5 + Ke) = 0``: the actuator "disconnected".
    """
    L = fl.locus
    lim = _first_unstable(L.limits.crossings)
    end = L.gains.size if lim is None else int(np.searchsorted(L.gains, lim.gain, "right"))
    at = "the stability limit" if lim is not None else "the end of the locus"
    al = _band_branches(L, ACTUATOR_LOAD_BAND)
    measures: list[Measure] = []
    mono = decay_falls = zeta_falls = bool(al)
    for j in al:
        br = L.poles[:end, j]
        mag = np.abs(br)
        mono &= bool(np.all(np.diff(mag) <= 1e-9 * mag[:-1]))
        decay = -br.real
        decay_falls &= bool(decay[-1] < decay[0])
        z = damping(br)
        zeta_falls &= bool(z[-1] < z[0])
        measures += [
            Measure("actuator/load |s| at the start", float(mag[0]), "rad/s"),
            Measure(f"actuator/load |s| at {at}", float(mag[-1]), "rad/s"),
            Measure("actuator/load decay rate −Re s at the start", float(decay[0]), "1/s"),
            Measure(f"actuator/load decay rate −Re s at {at}", float(decay[-1]), "1/s"),
            Measure("actuator/load damping ratio at the start", float(z[0]), "1"),
            Measure(f"actuator/load damping ratio at {at}", float(z[-1]), "1"),
            Measure(f"actuator/load |s| at the largest {L.vary} computed "
                    f"({L.gains[-1]:.3g} {L.unit})", float(abs(L.poles[-1, j])), "rad/s"),
        ]
    notes = ["the actuator/load poles' magnitude falls monotonically"
             if mono else "the actuator/load poles' magnitude does not fall monotonically"]
    ok = mono
    if damping_claimed:
        notes.append(
            ("their decay rate −Re s falls" if decay_falls else "their decay rate does not fall")
            + (" and so does their damping ratio" if zeta_falls else
               ", but their damping ratio rises (less damped in decay rate only)")
        )
    jc = band_crossing(L.limits.crossings, JITTER_BAND)
    if jc is not None:
        measures += [Measure(f"jitter crossing {L.vary}", jc.gain, L.unit),
                     Measure("jitter crossing ω", jc.omega, "rad/s")]
    if jitter_claimed:
        first = jc is not None and lim is jc
        ok &= first
        notes.append("the actuator/structure poles are the first to cross" if first
                     else "the actuator/structure poles do not cross first")
    if free_handle:
        sysm = fl.problem.system
        p = sysm.master if isinstance(sysm, Teleoperator) else sysm.params
        bare = np.roots([p.M5 + p.M6, p.B5 + p.B6, p.K5 + p.Ke])
        last = L.poles[-1, al] if al else np.zeros(0, complex)
        d = _closest_zero(last, bare)
        ok &= d <= 0.01
        measures.append(Measure("relative distance of the branch end to the bare-load poles "
                                f"({bare[0].real:.4g} ± {abs(bare[0].imag):.4g}j rad/s)", d, "1"))
        notes.append("the branch ends on the poles of the master's bare load" if d <= 0.01
                     else "the branch does not end on the bare load's poles")
    if not ok:
        verdict = Verdict.FAILS
    elif damping_claimed and not (decay_falls and zeta_falls):
        verdict = Verdict.PARTLY if decay_falls or zeta_falls else Verdict.FAILS
    else:
        verdict = Verdict.HOLDS
    return Claim(
        key, section, statement, verdict,
        f"Along the locus of {fl.key}, the branch that starts in the actuator/load band "
        f"({ACTUATOR_LOAD_BAND[0]:g}–{ACTUATOR_LOAD_BAND[1]:g} rad/s) is followed up to the first "
        "crossing (or the end); crossings are classified by frequency band.",
        tuple(measures), "; ".join(notes) + ".",
    )


def _load_poles_to_zeros(fl: FigureLocus) -> Claim:
    L = fl.locus
    zs = _band_poles(L.zeros if L.zeros is not None else np.zeros(0, complex), ACTUATOR_LOAD_BAND)
    end = L.poles[-1]
    dist = [float(np.min(np.abs(end - z)) / abs(z)) for z in zs]
    no_cross = band_crossing(L.limits.crossings, ACTUATOR_LOAD_BAND) is None and band_crossing(
        L.limits.crossings, ACTUATOR_LOAD_BAND, "stable") is None
    ok = bool(zs.size) and no_cross and max(dist) < 0.01
    ms = [Measure("actuator/load zero, imaginary part", float(z.imag), "rad/s") for z in zs]
    ms += [Measure("actuator/load zero, real part", float(z.real), "rad/s") for z in zs]
    ms += [Measure("relative distance of the nearest pole at the last value", d, "1") for d in dist]
    ms += [Measure("last value computed", float(L.gains[-1]), L.unit)]
    return Claim(
        "load_poles_approach_zeros", "3.1, Figure 4(A)",
        "As Kp rises the actuator/load poles become less damped and grow, but do not cross the "
        "imaginary axis: they approach the open-loop zeros set by the structure's damping.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "No crossing of the Figure 4(A) locus lies in the actuator/load band; the distance from "
        "each complex zero in that band to the nearest pole at the locus' last value.",
        tuple(ms),
    )


def _reduced_zeros(fl: FigureLocus) -> Claim:
    L = fl.locus
    sysm = _teleoperator(fl.problem)
    slave = _effector_poles(sysm.slave, sysm.slave_order, fl.problem.gains.get("slave.Kf", 0.0))
    slave_js = _band_poles(slave, JITTER_BAND)
    zs = _band_poles(L.zeros if L.zeros is not None else np.zeros(0, complex), JITTER_BAND)
    on_slave = _closest_zero(slave_js, zs)
    ms = [Measure("slave effector's actuator/structure pole (Kp = 0), |s|",
                  float(abs(slave_js[0])) if slave_js.size else math.nan, "rad/s"),
          Measure("relative distance of that pole to the nearest zero", on_slave, "1")]
    ok = bool(zs.size) and on_slave <= _COINCIDE
    for z in zs:
        j = int(np.argmin(np.abs(L.poles[-1] - z)))
        d = float(abs(L.poles[-1, j] - z) / abs(z))
        from_load = abs(L.start[j]) < ACTUATOR_LOAD_BAND[1]
        ok &= d <= 0.01 and from_load
        ms += [Measure("start of the branch ending at that zero, |s|", float(abs(L.start[j])),
                       "rad/s"),
               Measure(f"its relative distance to the zero at {L.vary} = {L.gains[-1]:.3g} "
                       f"{L.unit}", d, "1")]
    return Claim(
        "reduced_load_poles_to_slave_zeros", "4.2, Figure 8(A)",
        "In the reduced model the master's actuator/load poles approach open-loop zeros due to "
        "the slave's actuator/structure interaction, not the master's own structural zeros "
        "(which this model no longer has).",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "The complex zeros of the Figure 8(A) loop in the jitter band against the poles of the "
        "slave's third-order effector at Kp = 0; the branch that ends at each zero and where it "
        "starts.",
        tuple(ms),
    )


def _jitter_limits(figs: Mapping[str, FigureLocus]) -> Claim:
    ms = []
    ok = True
    for key in ("fig4a", "fig7a", "fig8a"):
        L = figs[key].locus
        first = _first_unstable(L.limits.crossings)
        inband = first is not None and JITTER_BAND[0] <= first.omega < JITTER_BAND[1]
        ok &= inband
        if first is not None:
            ms += [Measure(f"{key}: first crossing {L.vary}", first.gain, L.unit),
                   Measure(f"{key}: first crossing ω", first.omega, "rad/s")]
    return Claim(
        "jitter_limits", "4.1 and 4.2",
        "The same mode, the actuator/structure interaction (high-frequency jitter), is the first "
        "to cross for the effector, the teleoperator and the reduced teleoperator.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        f"The first crossing to instability of Figures 4(A), 7(A) and 8(A), classified by "
        f"frequency: jitter band {JITTER_BAND[0]:g}–{JITTER_BAND[1]:g} rad/s.",
        tuple(ms),
    )


def _sum_rule(fig7a: Problem, effector_limit: float,
              slave_gains: Sequence[float] = (0.0, 5000.0, 10000.0, 20000.0, 30000.0)) -> Claim:
    ms = []
    worst = 0.0
    for ks in slave_gains:
        p = path_along(fig7a.system, {**fig7a.gains, "slave.Kp": ks}, "master.Kp")
        c = _first_unstable(crossings(p, 0.0, np.inf))
        if c is None:
            worst = math.inf
            continue
        total = c.gain + ks
        worst = max(worst, abs(total - effector_limit) / effector_limit)
        ms.append(Measure(f"master.Kp limit + slave.Kp, slave.Kp = {ks:g} V/m", total, "V/m"))
    ms.append(Measure("largest relative difference from the effector limit", worst, "1"))
    return Claim(
        "sum_rule", "4.1",
        "The position gains add: at the teleoperator's limit Kp,master + Kp,slave equals the "
        "effector's limit.",
        Verdict.HOLDS if worst <= 1e-9 else Verdict.FAILS,
        "The exact master.Kp limit of the Figure 7(A) teleoperator at several slave.Kp, plus "
        "slave.Kp, against the Figure 4(A) limit (relative tolerance 1e-9).",
        tuple(ms),
        "Exact for identical sides without a channel: the difference of the two sides' states "
        "obeys one effector's equations with Kp = Kp,master + Kp,slave, and their sum the open "
        "loop's.",
    )


def _triad_claims(figs: Mapping[str, FigureLocus]) -> tuple[Claim, ...]:
    out = []
    f7 = figs["fig7a"]
    tel = _teleoperator(f7.problem)
    eff = _effector_poles(tel.master, tel.master_order, f7.problem.gains.get("master.Kf", 0.0))
    t7 = triads(f7.locus)
    sep7 = triad_separation(f7.locus)
    on_zero = _closest_zero(eff, f7.locus.zeros)
    cancelled = _closest_zero(eff, np.asarray(t7)) if t7 else math.inf
    ok = len(t7) == eff.size and cancelled <= _COINCIDE
    out.append(Claim(
        "triads_tenth_order", "4.1, Figure 7(A)",
        "For each pole of the fifth-order effector there is a pole-zero-pole triad in the "
        "tenth-order teleoperator: a zero on the effector's pole, a pole that stays there and "
        "one that migrates.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        "Zeros of the master.Kp loop of Figure 7(A) on which a pole sits at every computed gain "
        f"(relative distance ≤ {_COINCIDE:g}), against the poles of one effector (Kp = 0).",
        (Measure("effector poles", float(eff.size), "count"),
         Measure("triads", float(len(t7)), "count"),
         Measure("largest distance of an effector pole to a zero (relative)", on_zero, "1"),
         Measure("largest separation of a triad's fixed pole from its zero along the locus "
                 "(relative)", float(np.max(sep7[sep7 <= _COINCIDE])) if t7 else math.inf, "1")),
    ))
    for key, section, why in (
        ("fig9a", "5, Figure 9(A)", "the lag"),
        ("fig8a", "4.2, Figure 8(A)", "the unequal reduced models"),
    ):
        fl = figs[key]
        tr = triads(fl.locus)
        sep = triad_separation(fl.locus)
        out.append(Claim(
            f"triads_absent_{key}", section,
            f"The pole-zero-pole triads are no longer present with {why}.",
            Verdict.HOLDS if not tr else Verdict.FAILS,
            f"Triads of the {key} locus as above; for each zero, the largest relative distance "
            "from it to the nearest pole along the locus, and the smallest such distance over the "
            "zeros (0 for a triad).",
            (Measure("triads", float(len(tr)), "count"),
             Measure("zeros", float(sep.size), "count"),
             Measure("closest approach to a triad (smallest separation over the zeros)",
                     float(np.min(sep)) if sep.size else math.inf, "1"),
             Measure("natural frequency of that zero",
                     float(abs(np.asarray(fl.locus.zeros)[np.argmin(sep)])) if sep.size
                     else math.nan, "rad/s")),
        ))
    return tuple(out)


def _lag_claims(fig9a: FigureLocus) -> tuple[Claim, ...]:
    prob = fig9a.problem
    tel = _teleoperator(prob)
    vary, _, _ = _locus_request(prob)
    with_lag = path_along(tel, prob.gains, vary)
    without = path_along(_with_lag(tel, 0.0), prob.gains, vary)
    jit_shift = 0.0
    al_shift = 0.0
    more_damped = True
    higher = True
    rows = []
    for g in LAG_COMPARISON_GAINS:
        a, b = without.poles(g), with_lag.poles(g)
        ja, jb = _band_poles(a, JITTER_BAND), _band_poles(b, JITTER_BAND)
        if ja.size and jb.size:
            jit_shift = max(jit_shift, max(float(np.min(np.abs(jb - s)) / abs(s)) for s in ja))
        la, lb = _band_poles(a, ACTUATOR_LOAD_BAND), _band_poles(b, ACTUATOR_LOAD_BAND)
        if la.size and lb.size:
            al_shift = max(al_shift, max(float(np.min(np.abs(lb - s)) / abs(s)) for s in la))
            za, zb = damping(la), damping(lb)
            k = int(np.argmax(zb))
            more_damped &= bool(zb[k] > np.max(za))
            higher &= bool(abs(lb[k]) > np.max(np.abs(la)))
            rows.append((g, float(np.max(za)), float(zb[k]), float(np.max(np.abs(la))),
                         float(abs(lb[k])), float(np.min(zb))))
    T = tel.to_slave.T
    ms_d = []
    for g, za, zb, wa, wb, zmin in rows:
        ms_d += [Measure(f"master.Kp = {g:g} V/m: damping ratio without lag", za, "1"),
                 Measure(f"master.Kp = {g:g} V/m: damping ratio with lag (most damped)", zb, "1"),
                 Measure(f"master.Kp = {g:g} V/m: |s| without lag", wa, "rad/s"),
                 Measure(f"master.Kp = {g:g} V/m: |s| with lag (most damped pair)", wb, "rad/s"),
                 Measure(f"master.Kp = {g:g} V/m: least damping ratio with lag", zmin, "1")]
    gains_txt = f"master.Kp = {LAG_COMPARISON_GAINS[0]:g}…{LAG_COMPARISON_GAINS[-1]:g} V/m"
    damped = Claim(
        "lag_damps_load_poles", "5, Figure 9(A)",
        "The lag shifts some actuator/load poles to the left: more damped, with a higher natural "
        "frequency, at equal gains.",
        Verdict.HOLDS if more_damped and higher else (
            Verdict.PARTLY if more_damped else Verdict.FAILS),
        f"Poles of the Figure 9(A) path (T = {T * 1e3:.4g} ms) and of the same teleoperator without "
        f"lag at {gains_txt}: the most damped actuator/load pair with lag against the "
        "actuator/load pair without.",
        tuple(ms_d),
        ("The most damped actuator/load pair with lag is better damped than without at every "
         "gain compared" if more_damped else "The lag does not raise the damping at every gain")
        + ("; its natural frequency is higher." if higher else
           "; but its natural frequency is lower, not higher.")
        + (f" Another actuator/load pair loses damping with the lag (least damping ratio "
           f"{rows[-1][5]:.3g} against {rows[-1][1]:.3g} without, at master.Kp = "
           f"{rows[-1][0]:g} V/m): the pair that crosses at the Figure 9 gain."
           if rows and rows[-1][5] < rows[-1][1] else ""),
    )
    jitter = Claim(
        "lag_leaves_jitter", "5, Figure 9(A)",
        "The actuator/structure (jitter) poles remain relatively unchanged by the lag.",
        Verdict.HOLDS if jit_shift <= _JITTER_SHIFT_MAX and jit_shift < al_shift else Verdict.FAILS,
        f"At {gains_txt}, each pole without lag is matched to the nearest with lag in the same "
        f"band; the largest move relative to |s|. Threshold for \"almost unchanged\": "
        f"{_JITTER_SHIFT_MAX:.0%} and less than the actuator/load poles move.",
        (Measure("largest relative move of a jitter pole", jit_shift, "1"),
         Measure("largest relative move of an actuator/load pole", al_shift, "1")),
    )
    return damped, jitter


def _force_gain_offsets_lag(fig9b: FigureLocus) -> Claim:
    L = fig9b.locus
    iv = L.limits.stable_intervals
    starts_unstable = not iv or iv[0][0] > L.limits.low
    ok = starts_unstable and bool(iv)
    ms = [Measure(f"stable {L.vary} interval {k + 1}: from", a, L.unit) for k, (a, _) in
          enumerate(iv)]
    ms += [Measure(f"stable {L.vary} interval {k + 1}: to", b, L.unit) for k, (_, b) in
           enumerate(iv)]
    cs = band_crossing(L.limits.crossings, ACTUATOR_LOAD_BAND, "stable")
    if cs is not None:
        ms.append(Measure("actuator/load poles return to the left half-plane at ω", cs.omega,
                          "rad/s"))
    return Claim(
        "force_gain_offsets_lag", "6 (conclusions), Figure 9(B)",
        "The degradation the delay causes can be minimized by increasing the force gain.",
        Verdict.HOLDS if ok else Verdict.FAILS,
        f"Stability along the Figure 9(B) locus ({L.vary}, lag as in Figure 9(A), both position "
        "gains as in the file): unstable without force feedback, and the stable intervals of "
        f"{L.vary}.",
        tuple(ms),
        "With the lag the teleoperator is unstable at these position gains without force "
        "feedback (the actuator/load poles have crossed); the master's force gain brings them "
        "back, until the actuator/structure poles cross." if ok else "",
    )


def _fig5a_body(params: Params, kps: Sequence[float] = (1e3, 1e4, 1e5, 1e6)) -> tuple[Measure, ...]:
    p = path_along(Effector(params, 2), {"Kf": 0.0}, "Kp")
    out = []
    for k in kps:
        s = p.poles(k)
        s = s[s.imag > 0]
        if s.size:
            out.append(Measure(f"Re s of the complex pair at Kp = {k:g} V/m", float(s[0].real),
                               "rad/s"))
    return tuple(out)


# --------------------------------------------------------------------------- everything
