"""The paper reproduced: figures (PNG) and a Markdown report set beside the paper's numbers.

:func:`write_reproduction` reads the figure problems (``problems/fig4a.toml`` …), computes
everything with :func:`teleop_design.paper.reproduce.reproduce`, draws each figure part with
:func:`teleop_design.plots.locus.save_locus_plot` and writes ``report.md``. It is the only
function here that touches files; :func:`reproduction_markdown` builds the text from results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

from .. import __version__
from .._markdown import table as _table
from ..errors import RequestError
from ..problem_file import Problem, load_problem
from .reproduce import reproduce
from .results import (
    ACTUATOR_LOAD_BAND,
    FIGURES,
    JITTER_BAND,
    Claim,
    DigitalLimits,
    FigureLocus,
    LagFit,
    Measure,
    Reproduction,
    TrueDelay,
)

__all__ = [
    "REPORT_NAME", "default_problems_dir", "load_figure_problems", "reproduction_files",
    "reproduction_markdown", "write_reproduction",
]

REPORT_NAME = "report.md"
"""File name of the Markdown report."""

PAPER = ("K. B. Biggers, S. C. Jacobsen, C. C. Davis, *Linear Analysis of a Force Reflective "
         "Teleoperator* (University of Utah, Center for Engineering Design)")

_CAPTIONS: dict[str, tuple[str, str]] = {
    # key: (short plot title, the paper's figure as described in its caption and text)
    "fig4a": ("Figure 4(A): effector, order 5, Kf = 0, varying Kp",
              "Root locus of the fifth-order effector with Kf = 0, varying Kp from 0 to ∞ "
              "(section 3.1)."),
    "fig4b": ("Figure 4(B): effector, order 5, Kp = 10000 V/m, varying Kf",
              "The same system with Kp = 10000 (the text says \"volts/newton\"; read as V/m), "
              "varying Kf (section 3.1)."),
    "fig5a": ("Figure 5(A): effector, order 2, Kp = 10000 V/m, varying Kf",
              "Second-order effector (rigid structure, moving load, L = 0). Caption: varying Kf, "
              "Kp = 10000 V/m; body text: Kf = 0, varying Kp. The caption is followed (see "
              "*Readings*)."),
    "fig5b": ("Figure 5(B): effector, order 3, Kp = 10000 V/m, varying Kf",
              "Third-order effector (compliant structure, slow load), Kp constant, varying Kf "
              "(section 3.2)."),
    "fig7a": ("Figure 7(A): teleoperator 5+5, Kf = 0, slave Kp = 10000 V/m, varying master Kp",
              "Tenth-order master/slave system, Kf,master = Kf,slave = 0, Kp,slave = 10000 V/m, "
              "varying Kp,master (section 4.1)."),
    "fig7b": ("Figure 7(B): teleoperator 5+5, Kp = 10000 V/m both, slave Kf = 0, varying master Kf",
              "Kp,master = Kp,slave = 10000 V/m, Kf,slave = 0, varying Kf,master (section 4.1)."),
    "fig8a": ("Figure 8(A): reduced teleoperator (master 2, slave 3), Kf = 0, slave Kp = 10000 "
              "V/m, varying master Kp",
              "Reduced fifth-order model (second-order master, third-order slave in solid "
              "contact), Kf = 0, Kp,slave = 10000 V/m, varying Kp,master (section 4.2)."),
    "fig8b": ("Figure 8(B): reduced teleoperator, Kp = 10000 V/m both, varying master Kf",
              "The same system with Kp,master = Kp,slave = 10000 V/m, varying the master's force "
              "gain (section 4.2; the text calls this plot a second \"Figure 8(A)\")."),
    "fig9a": ("Figure 9(A): teleoperator 5+5 with a lag each way, Kf = 0, slave Kp = 10000 V/m, "
              "varying master Kp",
              "Twelfth-order system: a first-order lag between master and slave each way, "
              "Kf = 0, Kp,slave = 10000 V/m, varying Kp,master (section 5). T is not given; the "
              "file uses the T solved for below."),
    "fig9b": ("Figure 9(B): teleoperator 5+5 with lags, Kp = 10000 V/m both, varying master Kf",
              "Caption: Kp,master = Kp,slave = \"???\" V/m, varying Kf. Chosen: 10000 V/m both "
              "and Kf,master varied with Kf,slave = 0, as in Figure 7(B)."),
}


def default_problems_dir() -> Path:
    """The figure problems shipped inside the package (``problems/`` at the top of a checkout
    is a link to the same folder)."""
    return Path(__file__).resolve().parent.parent / "problems"


def load_figure_problems(directory: Path | None = None) -> dict[str, Problem]:
    """Read ``<directory>/<key>.toml`` for every key of :data:`~teleop_design.paper.results.FIGURES`.

    Raises
    ------
    RequestError
        The directory does not exist.
    ProblemFileError
        A figure's file is missing or invalid (names the file and the key).
    """
    d = default_problems_dir() if directory is None else Path(directory)
    if not d.is_dir():
        raise RequestError(f"problem directory {str(d)!r} does not exist (it holds fig4a.toml ...)")
    return {k: load_problem(d / f"{k}.toml") for k in FIGURES}


def reproduction_files() -> tuple[str, ...]:
    """The names :func:`write_reproduction` writes (so a caller can check them first)."""
    return (*(f"{k}.png" for k in FIGURES), REPORT_NAME)


def write_reproduction(out_dir: Path, *, problems_dir: Path | None = None) -> list[Path]:
    """Write every figure of the paper as PNG and the Markdown report into ``out_dir``.

    Writes ``fig4a.png`` … ``fig9b.png`` and ``report.md`` (overwriting files of those names)
    and touches nothing else in ``out_dir``, which is created if needed.

    Parameters
    ----------
    out_dir
        Output directory.
    problems_dir
        Where the figure problems are (default: :func:`default_problems_dir`).

    Returns
    -------
    list of Path
        The files written: the ten figures, then the report.

    Raises
    ------
    RequestError
        ``out_dir`` exists and is not a directory, or cannot be created.
    ProblemFileError
        A figure problem is missing or invalid.
    """
    from ..plots.locus import save_locus_plot

    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RequestError(f"output {str(out)!r} exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RequestError(f"output directory {str(out)!r} cannot be created ({exc.strerror})") from None
    rep = reproduce(load_figure_problems(problems_dir))
    written: list[Path] = []
    files: dict[str, str] = {}
    for fl in rep.figures:
        target = out / f"{fl.key}.png"  # the names of reproduction_files()
        save_locus_plot(fl.locus, target, title=_CAPTIONS[fl.key][0])
        written.append(target)
        files[fl.key] = target.name
    report = out / REPORT_NAME
    report.write_text(reproduction_markdown(rep, files), encoding="utf-8")
    written.append(report)
    return written


# --------------------------------------------------------------------------- Markdown


def _g(x: float, digits: int = 6) -> str:
    """A number to ``digits`` significant figures (``∞``, ``—`` for NaN)."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    return f"{x:.{digits}g}".replace("-", "−")


def _measure_table(measures: tuple[Measure, ...]) -> list[str]:
    """Measures as a table; ``"row: column"`` names forming a full grid are pivoted."""
    parts = [m.name.split(": ", 1) for m in measures]
    if measures and all(len(p) == 2 for p in parts):
        rows = list(dict.fromkeys(p[0] for p in parts))
        cols = list(dict.fromkeys(p[1] for p in parts))
        grid = {(p[0], p[1]): m for p, m in zip(parts, measures)}
        if len(grid) == len(rows) * len(cols) == len(measures) and len(rows) > 1:
            units = {c: grid[(rows[0], c)].unit for c in cols}
            header = [""] + [f"{c} ({units[c]})" for c in cols]
            return _table(header, [[r] + [_g(grid[(r, c)].value) for c in cols] for r in rows])
    return _table(["computed", "value", "unit"], [[m.name, _g(m.value), m.unit] for m in measures])


def reproduction_markdown(rep: Reproduction, figure_files: Mapping[str, str] | None = None) -> str:
    """The report as Markdown.

    Parameters
    ----------
    rep
        The results of :func:`teleop_design.paper.reproduce.reproduce`.
    figure_files
        Figure key -> image file name (relative to the report), for the image links.
    """
    files = dict(figure_files or {})
    L: list[str] = []
    L += [
        "# The paper, reproduced",
        "",
        f"{PAPER}, recomputed with teleop-design {__version__}. The model is "
        "`teleop_design/docs/model.md`: Table 1 with Km = 51.9×10⁻³ N·m/A (the table's ×10³ is a "
        "typo), the drive rigid, the position sensor on the drive (x3) and the force sensor on "
        "the structure. Every figure part is a problem file in `problems/` (`fig4a.toml` … "
        "`fig9b.toml`) and everything below is computed from those files. Units are SI: Kp in "
        "V/m, Kf in V/N, frequencies in rad/s.",
        "",
        "Crossings of the imaginary axis are exact (generalized eigenvalues of the loop, refined "
        "by Newton's method; no gain grid). Modes are told apart by natural frequency: "
        f"actuator/load {ACTUATOR_LOAD_BAND[0]:g}–{ACTUATOR_LOAD_BAND[1]:g} rad/s, "
        f"actuator/structure (\"jitter\") {JITTER_BAND[0]:g}–{JITTER_BAND[1]:g} rad/s.",
        "",
    ]
    L += _numbers(rep)
    L += _readings(rep)
    L += _sum_rule_section(rep)
    L += _stiffness(rep)
    L += _lag(rep)
    if rep.true_delay is not None:
        L += _true_delay(rep.true_delay)
    if rep.digital is not None:
        L += _digital(rep.digital)
    L += ["## The paper's statements, checked", ""]
    for c in rep.claims:
        L += _claim(c)
    L += ["## Figures", ""]
    for fl in rep.figures:
        L += _figure(fl, files.get(fl.key))
    return "\n".join(L).rstrip() + "\n"


def _digital(d: DigitalLimits) -> list[str]:
    c = d.continuous
    rows = [f"| continuous | {_g(c.effector_limit)} | {_g(c.effector_omega)} | 1 | "
            f"{_g(c.teleop_limit)} | {_g(c.teleop_omega)} | 1 |"]
    for r in d.rows:
        rate = f"{(r.rate or 0.0) / 1e3:g} kHz (Nyquist {_g(math.pi * (r.rate or 0.0))} rad/s)"
        rows.append(
            f"| {rate} | {_g(r.effector_limit)} | {_g(r.effector_omega)} | "
            f"{r.effector_limit / c.effector_limit:.4f} | {_g(r.teleop_limit)} | "
            f"{_g(r.teleop_omega)} | {r.teleop_limit / c.teleop_limit:.4f} |")
    return [
        "## A digital controller (section 5's \"digital control system\")",
        "",
        "The same limits with the law run by a computer at 1, 5 and 20 kHz: every measurement "
        "sampled, the command held (zero-order hold) with no computation delay, the exact "
        "sampled-data loop (`docs/digital.md`) and its exact unit-circle crossings. Figure 4(A)'s "
        "effector along Kp and Figure 7(A)'s teleoperator along Kp,master (Kp,slave as in the "
        "file).",
        "",
        "| controller | effector Kp limit (V/m) | crossing (rad/s) | of continuous | "
        "teleoperator Kp,master limit (V/m) | crossing (rad/s) | of continuous |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        *rows,
        "",
        "Sampling costs stiffness long before the Nyquist frequency: the crossing stays near "
        "the continuous jitter mode (about 1000 rad/s) while the hold's half-sample lag eats "
        "its phase margin. Paper 4.1's sum rule (Kp,master + Kp,slave at the teleoperator's "
        "limit equals the effector's limit) holds at every rate, as the symmetric pair's "
        "characteristic polynomial depends on the sum of the position gains, sampled or not.",
        "",
    ]


def _numbers(rep: Reproduction) -> list[str]:
    rows = []
    for n in rep.numbers:
        agree = {True: "yes", False: "**no**", None: "—"}[n.agrees]
        tol = "—" if n.paper is None else f"±{_g(n.tolerance)}"
        rows.append([n.name, n.section, "—" if n.paper is None else _g(n.paper), _g(n.computed, 8),
                     n.unit, tol, agree])
    return ["## Numbers", "",
            "Tolerance: one unit of the paper's last printed digit (for \"half\", 0.01).", ""] + \
        _table(["quantity", "paper §", "paper", "computed", "unit", "tolerance", "agrees"], rows)


def _readings(rep: Reproduction) -> list[str]:
    body = rep.fig5a_body_reading
    re_txt = ", ".join(f"{_g(m.value, 6)} rad/s" for m in body)
    return [
        "## Readings and choices", "",
        "- **Figure 4(B)**: the text gives Kp = 10,000 \"volts/newton\"; a position gain is in "
        "V/m, so 10000 V/m is used.",
        "- **Figure 5(A)**: the caption says the second-order locus varies Kf at Kp = 10000 V/m; "
        "the body says Kf = 0, varying Kp. The caption is followed: it agrees with 5(B) (\"the "
        "same root locus for the third order system\", and the body also has 5(B) varying Kf at "
        "constant Kp), and the body's reading is degenerate for this model: with Kf = 0 the two "
        "poles of the second-order effector have a real part independent of Kp once complex "
        f"(computed at Kp = 10³, 10⁴, 10⁵, 10⁶ V/m: {re_txt}), a vertical line.",
        "- **Section 4.2**: the heading reads \"Third Order Master and Second Order Slave\", but "
        "its body makes the master the second-order model (operator-held, rigid structure, no "
        "inductance) and the slave the third-order one (load held by the stiff contact); "
        "model.md agrees with the body, which is followed.",
        "- **Figure 8**: the caption repeats its (B) sentence and the text names the force-gain "
        "plot \"Figure 8(A)\" a second time; 8(B) is taken as that force-gain plot, both Kp = "
        "10000 V/m, slave Kf = 0.",
        "- **Figure 9**: a first-order lag `T dy/dt = u − y` each way (the paper's \"each delay "
        "adds another order\", 10 → 12), with the same T both ways. T is not given; it is solved "
        "for below.",
        "- **Figure 9(B)**: the caption's position gains are \"???\". Chosen: Kp,master = "
        "Kp,slave = 10000 V/m, the value of every other (B) part, and Kf,master varied with "
        "Kf,slave = 0 as in 7(B). With the lag this starting point is unstable (see the "
        "statement on force gain and delay).",
        "",
    ]


def _sum_rule_section(rep: Reproduction) -> list[str]:
    c = rep.claim("sum_rule")
    rows = [[m.name, _g(m.value, 10), m.unit] for m in c.measures]
    return [
        "## Stability limits and the sum rule", "",
        "The effector (Figure 4(A)) and the teleoperator (Figure 7(A)) lose stability through the "
        "same actuator/structure mode at the same frequency, and Kp,master + Kp,slave at the "
        "teleoperator's limit equals the effector's limit for every slave gain tried:",
        "",
    ] + _table(["quantity", "value", "unit"], rows) + [
        "Why it is exact: with identical sides, no channel and Kd = 0, the difference of the "
        "master's and the slave's states obeys one effector's equations under "
        "Kp = Kp,master + Kp,slave, while their sum obeys the open loop (driven by the "
        "difference). The teleoperator's poles are therefore the effector's poles at "
        "Kp,master + Kp,slave together with the effector's poles at Kp = 0, which never move: "
        "these are the pole-zero-pole triads of section 4.1.",
        "",
    ]


def _stiffness(rep: Reproduction) -> list[str]:
    s = rep.stiffness
    rows = []
    for f, ke, ce, kt, ct, r, fr in zip(s.fractions, s.effector_stiffness, s.effector_closed_form,
                                        s.intersystem_stiffness, s.intersystem_closed_form,
                                        s.ratios, s.force_reflection):
        rows.append([_g(f, 3), _g(f * s.effector_limit), _g(ke), _g(ce),
                     _g(f * s.symmetric_limit), _g(kt), _g(ct), _g(fr, 5), _g(r, 5)])
    return [
        "## \"Half as stiff\"", "",
        "How stiffness is computed (model.md, section 3): the **effector's static stiffness** is "
        "F_ext/x5 at zero frequency with x_d = 0, from the closed-loop equations 0 = A x + B F_ext. "
        "The teleoperator's **intersystem stiffness** is k_is = F_h/x_h at zero frequency with the "
        "slave's load held fixed (x5,slave ≡ 0): the closed-loop equations at s = 0 are bordered "
        "with that constraint and the environment's force F_e on the slave's load as a Lagrange "
        "multiplier, and solved for F_h = 1 N. Force reflection is −F_e/F_h, the force the slave "
        "applies to the fixed environment over the operator's force. The teleoperator is taken "
        "with equal position gains (force reflection ratio about one) and both compared at equal "
        "fractions of their own largest stable position gain: "
        f"{_g(s.effector_limit)} V/m for the effector, {_g(s.symmetric_limit)} V/m for each side "
        "of the teleoperator (by the sum rule, half the effector's).",
        "",
    ] + _table(["fraction of limit", "effector Kp (V/m)", "effector F_ext/x5 (N/m)",
                "closed form (N/m)", "teleoperator Kp each (V/m)", "k_is (N/m)",
                "closed form (N/m)", "force reflection", "k_is / effector"], rows) + [
        "At zero frequency the servo is a spring: the drive pushes with Km·G/R newtons per volt, "
        f"so Kp acts as a spring c·Kp (c = Km·G/R = {_g(s.servo_constant, 5)} N/V) on the drive. "
        "The effector is that "
        "spring in series with the structure K4, in parallel with the load spring K5: "
        "F_ext/x5 = K5 + (1/K4 + 1/(c·Kp))⁻¹. With equal gains the two sides' servo forces are "
        "equal and opposite, one spring c·Kp between the two drives, so the path from handle to "
        "fixed slave load is K4, c·Kp and K4 in series: k_is = K5 + (2/K4 + 1/(c·Kp))⁻¹. At half "
        "the effector's gain this is K5 + ½ (1/K4 + 1/(c·Kp,eff))⁻¹: exactly half the effector's "
        "stiffness apart from the small load spring K5, which is why the computed ratio is "
        f"{_g(s.ratios[0], 5)} rather than 0.5. The paper's conclusion holds, and at every "
        "fraction of the limits, not only at the limits. (The closed forms are a check on the "
        "bordered solve, which is what the numbers come from.)",
        "",
    ]


def _lag(rep: Reproduction) -> list[str]:
    g = rep.lag
    rows = []
    P, W = _g(g.paper_gain), _g(g.paper_omega)
    for target, pts in ((f"gain = {P} V/m", g.by_gain), (f"ω = {W} rad/s", g.by_omega)):
        for p in pts:
            rows.append([target, _g(p.T * 1e3, 6), _g(p.gain, 7), _g(p.omega, 6),
                         _g(p.jitter_gain, 6), "yes" if p.first else "no (the jitter crosses first)"])
    finite = [(T, k) for T, k in zip(g.scan_T, g.scan_gain) if not math.isnan(k)]
    span = ""
    if finite:
        Tmin, kmin = min(finite, key=lambda t: t[1])
        span = (f"On the scan (T from {_g(g.scan_T[0] * 1e3, 3)} to {_g(g.scan_T[-1] * 1e3, 4)} ms, "
                f"{len(g.scan_T)} values, logarithmic) the actuator/load crossing exists for T "
                f"between about {_g(finite[0][0] * 1e3, 3)} and {_g(finite[-1][0] * 1e3, 3)} ms; its "
                f"gain is lowest, about {_g(kmin, 4)} V/m, near T = {_g(Tmin * 1e3, 3)} ms.")
    if g.reproduced is not None:
        r = g.reproduced
        verdict = (f"**T = {_g(r.T * 1e3, 5)} ms reproduces both numbers**: the crossing gain is "
                   f"{P} V/m (solved for) and its frequency is {_g(r.omega, 5)} rad/s, which "
                   f"rounds to the paper's {W} rad/s (within ±{_g(g.omega_tolerance)} rad/s). "
                   + ("It is the first loss of stability on the path; the jitter poles cross only "
                      f"at {_g(r.jitter_gain, 6)} V/m." if r.first else
                      "It is not the first loss of stability on the path."))
    else:
        verdict = (f"**No lag T reproduces both numbers**: no T that puts the crossing at {P} V/m "
                   f"gives a frequency within ±{_g(g.omega_tolerance)} rad/s of {W} rad/s.")
    at = g.at_problem
    file_txt = "" if at is None else (
        f"The problem files use T = {_g(at.T * 1e3, 4)} ms, which gives {_g(at.gain, 7)} V/m at "
        f"{_g(at.omega, 6)} rad/s.")
    f9 = rep.figure("fig9a")
    fixed = ", ".join(f"{k} = {_g(v)} {f9.problem.system.gain_unit(k)}"
                      for k, v in sorted(f9.problem.gains.items()))
    return [
        "## Figure 9's crossing: which lag?", "",
        f"The paper reports the actuator/load poles of the twelfth-order model crossing at {P} V/m "
        f"and {W} rad/s (section 5) without giving the lag. For each T (a first-order lag, the "
        f"same both ways) the exact crossings along {f9.locus.vary} ({fixed}; "
        "`problems/fig9a.toml`) are computed and the unstable crossing of lowest gain in the "
        "actuator/load band is taken; a logarithmic scan over T brackets every solution of "
        f"gain(T) = {P} V/m and of ω(T) = {W} rad/s, and Brent's method solves each to machine "
        "precision.",
        "",
    ] + _table(["target", "T (ms)", "crossing gain (V/m)", "ω (rad/s)",
                "jitter crossing (V/m)", "first to cross"], rows) + [
        verdict, "",
        _others(g) + span + " " + file_txt,
        "",
    ]


def _opt(x: float | None, digits: int = 5, scale: float = 1.0) -> str:
    return "—" if x is None else _g(x * scale, digits)


def _true_delay(td: TrueDelay) -> list[str]:
    kp = td.gains.get("master.Kp", 0.0)
    ks = td.gains.get("slave.Kp", 0.0)
    rows = [
        [
            _g(r.T * 1e3, 3),
            f"{_opt(r.lag_gain, 6)} ({_opt(r.lag_omega, 4)}, {r.lag_mode})",
            f"{_opt(r.delay_gain, 6)} ({_opt(r.delay_omega, 4)}, {r.delay_mode})",
            f"{_g(r.lag_drag, 6)} / {_g(r.delay_drag, 6)}",
            f"{_opt(r.lag_jitter_damping, 3)} / {_opt(r.delay_jitter_damping, 3)}",
            f"{_opt(r.lag_load_damping, 3)} / {_opt(r.delay_load_damping, 3)}",
        ]
        for r in td.rows
    ]
    first = next((r for r in td.rows if r.lag_mode != r.delay_mode), None)
    lk = (
        f"The delay-dependent Lyapunov–Krasovskii LMI (Jensen's inequality, cvxpy with Clarabel) "
        f"certifies every delay up to {_g(td.lk_bound * 1e3, 4)} ms each way, "
        f"{100 * td.lk_bound / td.delay_margin:.1f} % of the exact margin: the gap is the LMI's "
        "conservatism."
        if td.lk_bound is not None and td.delay_margin
        else f"The Lyapunov–Krasovskii LMI did not certify a delay here (status {td.lk_status})."
    )
    dm = "no delay destabilizes" if td.delay_margin is None else (
        f"{_g(td.delay_margin * 1e3, 6)} ms each way (at {_g(td.delay_margin_omega or 0.0, 5)} rad/s)"
    )
    return [
        "## Section 5 with a true delay",
        "",
        "The paper models the master–slave delay as a first-order lag. Here the same T is a pure "
        "delay e^(−sT) each way, analysed exactly: the rightmost characteristic roots of the "
        "delay system (Chebyshev collocation of its generator, refined by Newton's method on the "
        "characteristic equation) and its crossings along master.Kp (Kf = 0, "
        f"slave.Kp = {_g(ks)} V/m, searched up to {_g(td.search_top)} V/m). Drag and damping are "
        f"compared at master.Kp = {_g(kp)} V/m; damping is the smallest among the roots in each "
        "mode's band (negative: unstable).",
        "",
        *_table(
            ["T (ms)", "first crossing, lag: master.Kp V/m (rad/s, mode)",
             "first crossing, delay", "slew drag lag / delay (N·s/m)",
             "jitter damping lag / delay", "actuator/load damping lag / delay"],
            rows,
        ),
        "",
        "**Does a true delay change the paper's conclusions?** In part. The slew drag is the "
        "same for a lag and a delay of equal T (to first order in s both are 1 − sT), and it "
        "rises with T at every gain: the paper's point that delay raises slew drag stands. But "
        "the paper's \"the high frequency jitter is unchanged by the delay\" holds only for the "
        "lag: from a fraction of a millisecond the pure delay lowers the jitter mode's limit well "
        "below the lag's"
        + (
            f", and at T = {_g(first.T * 1e3, 3)} ms the first mode to go unstable is the "
            f"{first.delay_mode} mode under the delay but the {first.lag_mode} mode under the lag"
            if first is not None else ""
        )
        + ". With a delay the limit on the position gain comes sooner, so the trade-off between "
        "stiffness and free-space impedance is harsher than the lag suggests.",
        "",
        f"Delay margin at these gains with no channel: {dm}. {lk}",
        "",
    ]


def _others(g: LagFit) -> str:
    parts = []
    for p in g.by_gain:
        if p is g.reproduced:
            continue
        parts.append(
            f"The other solution of the gain equation, T = {_g(p.T * 1e3, 4)} ms, crosses at "
            f"{_g(p.omega, 4)} rad/s"
            + ("" if p.first else f", and only after the jitter mode has crossed at "
               f"{_g(p.jitter_gain, 5)} V/m")
            + ". "
        )
    if g.by_omega:
        offs = ", ".join(f"{_g(100 * (p.gain - g.paper_gain) / g.paper_gain, 3)} %"
                         for p in g.by_omega)
        parts.append(f"Matching the frequency instead puts the gain off {_g(g.paper_gain)} V/m "
                     f"by {offs}. ")
    return "".join(parts)


def _claim(c: Claim) -> list[str]:
    out = [f"### {c.statement}", "",
           f"Paper, section {c.section}. **Verdict: {c.verdict.value}.**", ""]
    if c.note:
        out += [c.note[0].upper() + c.note[1:], ""]
    out += [f"*How:* {c.how}", ""]
    if c.measures:
        out += _measure_table(c.measures)
    return out


def _figure(fl: FigureLocus, file: str | None) -> list[str]:
    title, caption = _CAPTIONS[fl.key]
    L = fl.locus
    cs = [[_g(c.gain, 8), L.unit, "∞" if math.isinf(c.omega) else _g(c.omega, 6), c.direction]
          for c in L.limits.crossings]
    iv = ", ".join(f"[{_g(a)}, {_g(b)})" for a, b in L.limits.stable_intervals) or "none"
    out = [f"### {title}", "", caption, "",
           f"Problem file: `problems/{fl.key}.toml`. Varied: {L.vary} ({L.unit}), "
           f"{L.gains.size} values from {_g(float(L.gains[0]))} to {_g(float(L.gains[-1]))}. "
           f"Stable for {L.vary} in {iv} {L.unit}.", ""]
    if file:
        out += [f"![{title}]({file})", ""]
    if cs:
        out += _table([f"crossing {L.vary}", "unit", "ω (rad/s)", "direction"], cs)
    return out
