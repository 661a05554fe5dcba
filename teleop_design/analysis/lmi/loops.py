"""The certificates of a closed loop: its ports ``(A, B, C, D)`` between named signals, and
the decay rate, H∞ norm, passivity and delay bound of the loop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..._threads import with_single_blas_thread
from ...errors import RequestError
from ...models.closed_loop import ClosedLoop
from ...models.system import System, as_loop
from ...params import suggest
from .decay import DecayRate, max_decay_rate
from .delay import DelayBound, delay_lk_bound
from .solver import Array, SolverOptions
from .transfer import HinfNorm, Passivity, hinf_norm, positive_real

__all__ = ["OutputSpec", "loop_ports", "port_selection", "loop_decay_rate", "loop_hinf_norm", "loop_passivity",
           "loop_delay_bound"]


OutputSpec = str | Mapping[str, float]
"""An output of a loop by name, or a linear combination ``{name: weight}``."""


def _index(names: list[str], name: str, what: str) -> int:
    if name not in names:
        raise RequestError(
            f"unknown {what} {name!r}{suggest(name, names)} ({what}s: {', '.join(names)})"
        )
    return names.index(name)


def loop_ports(
    system: System | ClosedLoop,
    inputs: Sequence[str],
    outputs: Sequence[OutputSpec],
    gains: Mapping[str, float] | None = None,
) -> tuple[Array, Array, Array, Array]:
    """``(A, B, C, D)`` of a delay-free loop from the named inputs to the named outputs.

    Parameters
    ----------
    system
        A system (closed with ``gains``) or a closed loop (``gains`` change its nominal
        gains; see :func:`~teleop_design.models.as_loop`); ``loop.inputs``, ``loop.outputs``
        name the signals.
    inputs
        Input names, e.g. ``("F_h",)``.
    outputs
        Output names, or ``{name: weight}`` combinations, e.g.
        ``[{"master.x3": 1.0, "slave.x3": -1.0}]`` for the position error (m).
    gains
        Gain values.

    Raises
    ------
    RequestError
        An unknown name, an empty selection, or a loop with an exact delay.
    """
    loop = as_loop(system, gains)
    if loop.has_delay:
        raise RequestError(
            "the loop has an exact delay; this LMI is for delay-free loops "
            "(use loop_delay_bound, or a 'pade' channel)"
        )
    cols, W = port_selection(loop, inputs, outputs)
    r = loop.realize()
    return r.A, r.B[:, cols], W @ r.C, (W @ r.D)[:, cols]


def port_selection(
    loop: ClosedLoop, inputs: Sequence[str], outputs: Sequence[OutputSpec]
) -> tuple[list[int], Array]:
    """The columns of ``loop``'s inputs named by ``inputs``, and the weights ``W`` that make
    ``outputs`` (names, or ``{name: weight}`` combinations) of the loop's outputs: the transfer
    studied is ``W z`` from those inputs.

    Raises
    ------
    RequestError
        No input or output selected, an unknown name (the closest suggested), or an empty
        combination.
    """
    if not inputs or not outputs:
        raise RequestError("select at least one input and one output")
    in_names = [s.name for s in loop.inputs]
    out_names = [s.name for s in loop.outputs]
    cols = [_index(in_names, name, "input") for name in inputs]
    W = np.zeros((len(outputs), len(out_names)))
    for i, spec in enumerate(outputs):
        items = {spec: 1.0} if isinstance(spec, str) else dict(spec)
        if not items:
            raise RequestError(f"output {i} is an empty combination")
        for name, w in items.items():
            W[i, _index(out_names, name, "output")] += float(w)
    return cols, W


def _loop_A(system: System | ClosedLoop, gains: Mapping[str, float] | None) -> Array:
    loop = as_loop(system, gains)
    if loop.has_delay:
        raise RequestError(
            "the loop has an exact delay; the decay-rate LMI is for delay-free loops "
            "(use loop_delay_bound)"
        )
    return loop.realize().A


@with_single_blas_thread
def loop_decay_rate(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    rtol: float = 1e-4,
    options: SolverOptions | None = None,
) -> DecayRate:
    """:func:`max_decay_rate` of a delay-free closed loop (a system closed with ``gains``, or
    a loop with ``gains`` changed: :func:`~teleop_design.models.as_loop`)."""
    return max_decay_rate(_loop_A(system, gains), rtol=rtol, options=options)


@with_single_blas_thread
def loop_hinf_norm(
    system: System | ClosedLoop,
    inputs: Sequence[str],
    outputs: Sequence[OutputSpec],
    gains: Mapping[str, float] | None = None,
    *,
    options: SolverOptions | None = None,
) -> HinfNorm:
    """:func:`hinf_norm` of a loop's transfer from ``inputs`` to ``outputs`` (see
    :func:`loop_ports`), in output units per input unit."""
    return hinf_norm(*loop_ports(system, inputs, outputs, gains), options=options)


@with_single_blas_thread
def loop_passivity(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    input: str = "F_h",
    output: str = "v_h",
    rtol: float = 1e-4,
    options: SolverOptions | None = None,
) -> Passivity:
    """:func:`positive_real` of a one-port of the loop, by default the operator port's
    admittance ``v_h / F_h`` (m/(N·s)) with the slave as the loop has it (free space unless
    the slave's ``Ke``, ``B6``, ``M6`` say otherwise)."""
    return positive_real(*loop_ports(system, (input,), (output,), gains), rtol=rtol, options=options)


@with_single_blas_thread
def loop_delay_bound(
    system: System | ClosedLoop,
    gains: Mapping[str, float] | None = None,
    *,
    rtol: float = 1e-3,
    options: SolverOptions | None = None,
) -> DelayBound:
    """:func:`delay_lk_bound` of a loop with exact delays.

    The loop's delays keep their ratios: the bound ``tau`` is the largest delay (s), the
    others scaled with it (``ratios`` = each delay over the largest).

    Raises
    ------
    RequestError
        The loop has no exact delay.
    """
    loop = as_loop(system, gains)
    if not loop.has_delay:
        raise RequestError(
            "the loop has no exact delay; give a channel model 'delay' or an extra_delay"
        )
    r = loop.realize()
    taus = [tau for tau, _ in r.delayed]
    top = max(taus)
    return delay_lk_bound(
        r.A, [M for _, M in r.delayed], ratios=[t / top for t in taus], rtol=rtol, options=options
    )
