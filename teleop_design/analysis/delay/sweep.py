"""Zeros of a key of the eigenvalues of a frequency-dependent loop, bracketed on an adaptive
frequency grid and refined by Brent's method along continuous branches (the delay margin's
and the gain crossings' sweeps; ``docs/delay.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from ..locus import sort_branches
from .roots import Array, CArray, Terms


def _low_rank(mats: Sequence[Array]) -> tuple[Array, list[Array]]:
    """``U`` (``n × r``) and ``C_i`` (``r × n``) with ``mats[i] = U C_i``."""
    S = np.hstack(list(mats))
    Uf, sv, Vt = np.linalg.svd(S, full_matrices=False)
    r = int(np.sum(sv > 1e-12 * sv[0])) if sv.size and sv[0] > 0 else 0
    U = Uf[:, :r] * sv[:r]
    n = mats[0].shape[1]
    return U, [Vt[:r, i * n : (i + 1) * n] for i in range(len(mats))]


def _loop_eigs(
    A: Array, fixed: Terms, U: Array, Cs: Sequence[tuple[float, Array]], omegas: Array
) -> CArray:
    """Eigenvalues of ``C(jω) (jωI − A − Σ B_j e^(−jωσ_j))⁻¹ U`` at each ω, shape ``(K, r)``.

    Rows where the matrix is singular (a root of the remaining system on the axis) are NaN.
    """
    n = A.shape[0]
    s = 1j * np.asarray(omegas, dtype=float)
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    for t, B in fixed:
        M = M - np.exp(-s * t)[:, None, None] * B[None]
    rhs = np.broadcast_to(U.astype(complex), (s.size,) + U.shape)
    try:
        X = np.linalg.solve(M, rhs)
    except np.linalg.LinAlgError:
        X = np.full((s.size,) + U.shape, np.nan, complex)
        for i in range(s.size):
            try:
                X[i] = np.linalg.solve(M[i], rhs[i])
            except np.linalg.LinAlgError:
                pass
    r = U.shape[1]
    C = np.zeros((s.size, r, n), complex)
    for t, Ci in Cs:
        C += np.exp(-s * t)[:, None, None] * Ci[None]
    H = C @ X
    if r == 1:
        return H[:, :, 0]
    out = np.full((s.size, r), np.nan, complex)
    ok = np.all(np.isfinite(H), axis=(1, 2))
    if np.any(ok):
        out[ok] = np.linalg.eigvals(H[ok])
    return out


def _zeros(
    eigs: Callable[[Array], CArray],
    key: Callable[[CArray], Array],
    grid: Array,
    max_points: int = 60000,
    wanted: Callable[[CArray], Array] | None = None,
) -> list[float]:
    """Frequencies where ``key`` of a branch of ``eigs(ω)`` (shape ``(K, r)``) is zero.

    ``key`` maps eigenvalues to [−1, 1]. The grid is halved where linear interpolation of the
    sorted keys misses the midpoint by more than 0.05, or a midpoint's sign differs from both
    ends (two zeros inside), up to 16 times; points where ``eigs`` is not finite are dropped.
    The eigenvalues are then joined into continuous branches (nearest-neighbour matching),
    each sign change of a branch's key is a bracket, and Brent's method refines it on the
    eigenvalue that continues the branch.

    ``wanted`` (optional) marks the eigenvalues a zero could matter at (a boolean array of
    ``eigs``' shape): a grid interval where no eigenvalue at either end is wanted is not
    halved, and a bracket whose branch is wanted at neither end is not refined. The caller
    chooses it with a margin (the gain crossings: ``|μ| ≥ 1/(4K)`` where a crossing needs
    ``|μ| = 1/|k| ≥ 1/K``), so only a branch that grows fourfold inside one interval of the
    grid could hide a zero that matters.
    """
    def sk(w: Array) -> tuple[CArray, Array, Array]:
        mu = eigs(w)
        live = (np.ones(mu.shape[0], bool) if wanted is None
                else np.any(wanted(mu), axis=1) | ~np.all(np.isfinite(mu), axis=1))
        return mu, np.sort(key(mu), axis=1), live

    xs = np.unique(grid)
    mus, ys, ws = sk(xs)
    good = np.all(np.isfinite(ys), axis=1)
    xs, mus, ys, ws = xs[good], mus[good], ys[good], ws[good]
    lo, hi, ylo, yhi = xs[:-1], xs[1:], ys[:-1], ys[1:]
    wlo, whi = ws[:-1], ws[1:]
    for _ in range(16):
        live = wlo | whi
        lo, hi, ylo, yhi, wlo, whi = lo[live], hi[live], ylo[live], yhi[live], wlo[live], whi[live]
        if lo.size == 0 or xs.size + lo.size > max_points:
            break
        mid = 0.5 * (lo + hi)
        mm, ym, wm = sk(mid)
        fin = np.all(np.isfinite(ym), axis=1)
        miss = np.abs(ym - 0.5 * (ylo + yhi)) > 0.05
        twice = (np.sign(ym) != np.sign(ylo)) & (np.sign(ym) != np.sign(yhi))
        bad = fin & np.any(miss | twice, axis=1)
        bad &= (hi - lo) > 1e-12 * np.maximum(hi, 1.0)
        xs, mus, ys = np.r_[xs, mid[fin]], np.r_[mus, mm[fin]], np.r_[ys, ym[fin]]
        lo, hi, ylo, yhi, mid, ym = lo[bad], hi[bad], ylo[bad], yhi[bad], mid[bad], ym[bad]
        wlo, whi, wm = wlo[bad], whi[bad], wm[bad]
        lo, hi = np.r_[lo, mid], np.r_[mid, hi]
        ylo, yhi = np.r_[ylo, ym], np.r_[ym, yhi]
        wlo, whi = np.r_[wlo, wm], np.r_[wm, whi]
    o = np.argsort(xs)
    xs, mus = xs[o], sort_branches(mus[o])
    keys = key(mus)
    mark = np.ones(mus.shape, bool) if wanted is None else wanted(mus)
    out: list[float] = []
    brackets: list[tuple[float, float, CArray, int]] = []
    for i in range(keys.shape[1]):
        y = keys[:, i]
        out += [float(x) for x in xs[y == 0]]
        brackets += [(float(xs[j]), float(xs[j + 1]), mus[j], i, mus[j + 1])
                     for j in np.flatnonzero((y[:-1] * y[1:] < 0)
                                             & (mark[:-1, i] | mark[1:, i]))]
    out += [r for r in _refine_zeros(eigs, key, brackets) if r is not None]
    return out


def _refine_zeros(
    eigs: Callable[[Array], CArray],
    key: Callable[[CArray], Array],
    brackets: Sequence[tuple[float, float, CArray, int, CArray]],
    chunk: int = 4096,
) -> list[float | None]:
    """:func:`_refine_zero` of every bracket ``(a, b, start, branch, end)`` at once
    (``start``, ``end``: the eigenvalues at ``a`` and ``b``, matched into branches).

    The same steps (the bracket cut into 32 pieces along which the branches are matched, the
    piece where the branch's key changes sign, the nearest eigenvalue to the branch's value
    there), with every bracket's evaluations of ``eigs`` in one call. A bracket is not cut
    where no other branch can be confused with it: one branch, or the branch moves across the
    bracket by less than a quarter of its distance to every other eigenvalue at both ends
    (then the nearest eigenvalue to its value at ``a`` is the branch). The piece is then
    bisected to ``1e-14`` relative (the tolerance :func:`_refine_zero` gives Brent's method)
    instead of Brent's one-at-a-time iteration. A piece whose ends do not change sign goes to
    :func:`_refine_zero` (cut again).
    """
    out: list[float | None] = [None] * len(brackets)
    for c0 in range(0, len(brackets), chunk):
        part = brackets[c0:c0 + chunk]
        a = np.array([p[0] for p in part])
        b = np.array([p[1] for p in part])
        cut = np.array([_confusable(p[2], p[4], p[3]) for p in part], bool)
        xs = a[:, None] + (b - a)[:, None] * np.linspace(0.0, 1.0, 33)[None, :]
        mus = np.full((len(part), 33, part[0][2].size), np.nan, complex)
        if np.any(cut):
            mus[cut] = eigs(xs[cut].ravel()).reshape(int(np.sum(cut)), 33, -1)
        idx, lo, hi, ref, piece = [], [], [], [], []
        for q, (_, _, start, branch, _end) in enumerate(part):
            if not cut[q]:
                idx.append(q)
                lo.append(a[q])
                hi.append(b[q])
                ref.append(start[branch])
                piece.append(start)
                continue
            m = mus[q]
            if not np.all(np.isfinite(m)):
                continue
            m = sort_branches(np.vstack([start[None, :], m]))[1:]
            y = key(m)[:, branch]
            hits = np.flatnonzero(y[:-1] * y[1:] <= 0)
            if hits.size == 0:
                continue
            k = int(hits[0])
            if y[k] == 0:
                out[c0 + q] = float(xs[q, k])
                continue
            idx.append(q)
            lo.append(xs[q, k])
            hi.append(xs[q, k + 1])
            ref.append(m[k, branch])
            piece.append(m[k])
        if not idx:
            continue
        lo_a, hi_a, ref_a = np.array(lo), np.array(hi), np.array(ref)

        def g(x: Array, ref_a: CArray = ref_a) -> Array:
            m = eigs(x)
            j = np.argmin(np.abs(m - ref_a[:, None]), axis=1)
            v = m[np.arange(x.size), j]
            return key(v[:, None])[:, 0]

        ga, gb = g(lo_a), g(hi_a)
        live = (ga * gb < 0) & np.isfinite(ga) & np.isfinite(gb)
        for t, q in enumerate(idx):
            if live[t]:
                continue
            if ga[t] == 0 or gb[t] == 0:
                out[c0 + q] = float(lo_a[t] if ga[t] == 0 else hi_a[t])
            else:
                out[c0 + q] = _refine_zero(eigs, key, float(lo_a[t]), float(hi_a[t]),
                                           piece[t], part[q][3], 1)
        # Illinois (regula falsi with the stale end's value halved): the bracket is kept, the
        # convergence superlinear; stopped at 1e-14 relative or an exact zero.
        side = np.zeros(lo_a.size)
        est = 0.5 * (lo_a + hi_a)
        for _ in range(100):
            act = live & (hi_a - lo_a > 1e-14 * np.maximum(np.abs(hi_a), 1e-300))
            if not np.any(act):
                break
            ia = np.flatnonzero(act)
            a_, b_, fa, fb = lo_a[ia], hi_a[ia], ga[ia], gb[ia]
            c = (a_ * fb - b_ * fa) / (fb - fa)
            bad = ~((c > a_) & (c < b_))
            c[bad] = 0.5 * (a_[bad] + b_[bad])
            fc = g(c, ref_a[ia])
            est[ia] = c
            zero = (fc == 0) | ~np.isfinite(fc)
            right = ~zero & (np.sign(fc) == np.sign(fb))
            left = ~zero & ~right
            # c replaces the end of its sign; the other end's value is halved if it stayed twice
            j = ia[right]
            hi_a[j], gb[j] = c[right], fc[right]
            ga[j[side[j] == -1]] *= 0.5
            side[j] = -1
            j = ia[left]
            lo_a[j], ga[j] = c[left], fc[left]
            gb[j[side[j] == 1]] *= 0.5
            side[j] = 1
            j = ia[zero]
            lo_a[j] = hi_a[j] = c[zero]
        for t, q in enumerate(idx):
            if live[t]:
                out[c0 + q] = float(est[t] if lo_a[t] == hi_a[t] else 0.5 * (lo_a[t] + hi_a[t]))
    return out


def _confusable(start: CArray, end: CArray, branch: int) -> bool:
    """Whether branch ``branch`` could be mistaken for another inside its bracket."""
    if start.size < 2:
        return False
    if not (np.all(np.isfinite(start)) and np.all(np.isfinite(end))):
        return True
    others = np.arange(start.size) != branch
    sep = min(float(np.min(np.abs(start[others] - start[branch]))),
              float(np.min(np.abs(end[others] - end[branch]))))
    return bool(abs(end[branch] - start[branch]) >= 0.25 * sep)


def _refine_zero(
    eigs: Callable[[Array], CArray],
    key: Callable[[CArray], Array],
    a: float,
    b: float,
    start: CArray,
    branch: int,
    depth: int = 0,
) -> float | None:
    """The zero of ``key`` on branch ``branch`` between ``a`` and ``b``, by Brent's method.

    Brent's method follows the branch by nearest eigenvalue to its value at ``a``; across a
    wide bracket that can jump to a neighbouring branch (then ``key`` has the same sign at both
    ends and the zero would be lost). The bracket is therefore first cut into 32 pieces along
    which the branches are matched step by step, and only the piece where the branch's key
    changes sign is handed to Brent's method, with the branch's value there as reference;
    if that still fails, the piece is cut again (up to 4 times).
    """
    xs = np.linspace(a, b, 33)
    mus = eigs(xs)
    if not np.all(np.isfinite(mus)):
        return None
    mus = sort_branches(np.vstack([start[None, :], mus]))[1:]
    y = key(mus)[:, branch]
    hits = np.flatnonzero(y[:-1] * y[1:] <= 0)
    if hits.size == 0:
        return None
    k = int(hits[0])
    lo, hi, ref = float(xs[k]), float(xs[k + 1]), mus[k, branch]
    if y[k] == 0:
        return lo

    def g(x: float) -> float:
        m = eigs(np.array([x]))[0]
        return float(key(m[np.argmin(np.abs(m - ref))][None, None])[0, 0])

    ga, gb = g(lo), g(hi)
    if ga == 0 or gb == 0:
        return lo if ga == 0 else hi
    if ga * gb < 0:
        return float(brentq(g, lo, hi, xtol=1e-14 * hi, rtol=1e-15))
    if depth >= 4 or hi - lo <= 1e-12 * max(hi, 1.0):
        return None
    return _refine_zero(eigs, key, lo, hi, mus[k], branch, depth + 1)


def _grid(omega_max: float, tau_max: float, features: CArray) -> Array:
    pts = [np.array([0.0]), np.geomspace(max(omega_max, 1e-300) * 1e-7, omega_max, 600)]
    if tau_max > 0:
        k = min(int(math.ceil(omega_max * tau_max * 16 / np.pi)) + 2, 20000)
        pts.append(np.linspace(0.0, omega_max, k))
    for r in features:
        if 0 < r.imag <= omega_max:
            width = max(abs(r.real), 1e-9 * abs(r))
            pts.append(r.imag + width * np.array([-10, -3, -1, -0.3, -0.1, 0, 0.1, 0.3, 1, 3, 10]))
    g = np.concatenate(pts)
    return np.unique(g[(g >= 0) & (g <= omega_max)])
