"""The loop cases of the nlp method: the closed loops whose characteristic roots it tracks
(the nominal loop, gains scaled by the common gain margin, changed channel delays, a contact),
balanced and in its variables."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ...errors import RequestError
from ...models.affine import Affine
from ...models.closed_loop import ClosedLoop
from ...models.system import System
from ..spec import DesignSpec
from .settings import FLOOR
from .variables import _at, _balance_vector, _balanced, _lift, _substitution

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


@dataclass
class _Case:
    """One closed loop on which root constraints act."""

    kind: Literal["nominal", "common_gain_margin", "delay_max", "Ke_max"]
    scenario: str
    value: float  # γ, T (s) or Ke (N/m); 1.0 for the nominal loop
    loop: ClosedLoop
    gain_scale: float
    E: Array
    A: Affine  # in the variables, balanced
    delayed: list[tuple[float, Affine]]  # in the variables, balanced
    norm: float  # ‖A‖ + Σ‖A_τ‖ (balanced, at the start), 1/s
    damping: bool
    abscissa: float | None

    @property
    def label(self) -> str:
        if self.kind == "nominal":
            return self.scenario
        what = {"common_gain_margin": f"gains × {self.value:g}",
                "delay_max": f"channel delay {self.value * 1e3:g} ms",
                "Ke_max": f"Ke = {self.value:g} N/m"}[self.kind]
        return f"{self.scenario}, {what}"

    def constraint_name(self) -> str:
        return "stable" if self.kind == "nominal" else self.kind

    def floor(self) -> float:
        return FLOOR * self.norm

    def omega_r(self, s: complex) -> float:
        return max(abs(s), self.floor())

    def matrices(self, phi: Array) -> tuple[Array, list[tuple[float, Array]]]:
        return _at(self.A, phi), [(t, _at(M, phi)) for t, M in self.delayed]

    def char_matrix(self, phi: Array, s: complex) -> CArray:
        A, dl = self.matrices(phi)
        M = s * self.E - A
        for tau, D in dl:
            M = M - np.exp(-s * tau) * D
        return M

    def null_vector(self, phi: Array, s: complex) -> CArray:
        _, _, Vh = np.linalg.svd(self.char_matrix(phi, s))
        v = Vh[-1].conj()
        if abs(s.imag) == 0.0:
            v = v * np.exp(-1j * np.angle(v[np.argmax(np.abs(v))]))
            v = v.real.astype(complex)
        return v / np.linalg.norm(v)

def make_case(spec: DesignSpec, kind: Any, scenario: str, value: float, system: System,
              gamma: float, phi0: Array) -> _Case:
    """The case of ``system`` with every gain scaled by ``gamma``, balanced at ``phi0`` by one
    diagonal similarity (its roots do not change)."""
    loop = system.closed_loop(spec.base_gains)
    sub = _substitution(spec, loop, gamma)
    A = _lift(loop.A, sub)
    dl = [(float(tau), _lift(M, sub)) for tau, M in loop.delayed]
    E = np.asarray(loop.E, float)
    if np.any(E - np.diag(np.diag(E))):
        raise RequestError("the nlp method needs a loop with a diagonal E")
    A_num = _at(A, phi0)
    S = np.abs(A_num) + sum((np.abs(_at(M, phi0)) for _, M in dl), np.zeros_like(A_num))
    S = S + np.abs(E)
    d = _balance_vector(S)
    Ab = _balanced(A, d)
    dlb = [(tau, _balanced(M, d)) for tau, M in dl]
    norm = float(np.linalg.norm(_at(Ab, phi0), 2)
                 + sum(np.linalg.norm(_at(M, phi0), 2) for _, M in dlb))
    c = spec.constraints
    nominal = kind == "nominal"
    return _Case(kind, scenario, value, loop, gamma, E, Ab, dlb, max(norm, 1e-300),
                 nominal and c.min_damping is not None,
                 c.spectral_abscissa if nominal else None)
