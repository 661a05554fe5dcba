"""Problem files (TOML) to systems, gains and requests, with every error a user can make.

A problem file::

    title = "Figure 7(A)"                     # optional
    [system]
    kind = "teleoperator"                     # or "effector"
    master_order = 5                          # effector: order = 5 | 3 | 2
    slave_order = 5
    [params]
    preset = "paper"                          # Table 1; any Table 1 name overrides it
    [params.master]                           # per-side overrides (teleoperator)
    M5 = 3.0
    [gains.master]                            # effector: [gains] with Kp, Kf, Kd
    Kp = 10000.0
    [gains.slave]
    Kp = 10000.0
    [channel]                                 # teleoperator only; model is required
    model = "lag"                             # none | lag | pade | delay
    T = 0.001                                 # s; T_to_slave / T_to_master per direction
    order = 3                                 # Padé order, 1 to 10 (used by "pade")
    [locus]                                   # defaults for `teleop-design locus`
    vary = "master.Kp"
    from = 0.0
    to = 1e5

Missing gains are 0; a missing order is 5. ``[locus] vary`` is checked against the system
(see :func:`~teleop_design.analysis.path.vary_names`). Errors are
:class:`~teleop_design.errors.ProblemFileError` naming the file and the key, with the closest
known key suggested for a misspelt one.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .analysis.path import vary_names
from .errors import ModelError, ParameterError, ProblemFileError
from .models.channel import CHANNEL_MODELS, Channel
from .models.effector import ORDERS
from .models.system import GAINS, Effector, System, Teleoperator
from .params import PARAM_INFO, PRESETS, Params, preset, suggest

__all__ = ["Problem", "LocusRequest", "load_problem", "parse_problem", "vary_problem"]

_TOP = ("title", "description", "system", "params", "gains", "channel", "locus", "design")
_SYSTEM_KEYS = {
    "effector": ("kind", "order"),
    "teleoperator": ("kind", "master_order", "slave_order"),
}
_CHANNEL_KEYS = ("model", "T", "T_to_slave", "T_to_master", "order")
_LOCUS_KEYS = ("vary", "from", "to")


@dataclass(frozen=True)
class LocusRequest:
    """The locus a problem file asks for by default: what varies, over which range."""

    vary: str
    low: float = 0.0
    high: float = math.inf


@dataclass(frozen=True)
class Problem:
    """A parsed problem file.

    Attributes
    ----------
    source
        The file it came from (``"<string>"`` when parsed from text).
    title
        A human title (the file name when the file gives none).
    system
        The effector or teleoperator.
    gains
        Gain values keyed like the system's gains (``"Kp"`` or ``"master.Kp"``).
    locus
        The default locus request, if the file has one.
    design
        The raw ``[design]`` table, for the design tools, or ``None``.
    """

    source: str
    title: str
    system: System
    gains: Mapping[str, float]
    locus: LocusRequest | None = None
    design: Mapping[str, Any] | None = field(default=None)


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file.

    Raises
    ------
    ProblemFileError
        The file is missing, unreadable, not TOML, or has an unknown key or a bad value.
    """
    p = Path(path)
    src = str(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ProblemFileError(src, None, "no such file") from None
    except IsADirectoryError:
        raise ProblemFileError(src, None, "is a directory, not a problem file") from None
    except UnicodeDecodeError:
        raise ProblemFileError(src, None, "is not UTF-8 text") from None
    except OSError as exc:
        raise ProblemFileError(src, None, f"cannot be read ({exc.strerror})") from None
    if text.startswith("\ufeff"):  # a byte-order mark, as some editors write
        text = text[1:]
    return parse_problem(text, src, default_title=p.stem)


def parse_problem(text: str, source: str = "<string>", default_title: str = "problem") -> Problem:
    """Parse problem-file text (see the module docstring for the format).

    Raises
    ------
    ProblemFileError
        Malformed TOML, an unknown key or a bad value.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(source, None, f"is not valid TOML: {exc}") from None
    err = _Err(source)
    err.keys(data, _TOP, "")
    title = data.get("title", default_title)
    if not isinstance(title, str):
        raise err("title", f"must be a string, got {title!r}")
    for key in ("description",):
        if key in data and not isinstance(data[key], str):
            raise err(key, f"must be a string, got {data[key]!r}")

    system_t = err.table(data, "system", required=True)
    kind = system_t.get("kind")
    if kind is None:
        raise err("system.kind", "is missing ('effector' or 'teleoperator')")
    if not isinstance(kind, str) or kind not in _SYSTEM_KEYS:
        raise err(
            "system.kind",
            f"must be 'effector' or 'teleoperator', got {kind!r}"
            + (suggest(kind, list(_SYSTEM_KEYS)) if isinstance(kind, str) else ""),
        )
    err.keys(system_t, _SYSTEM_KEYS[kind], "system")
    params_t = err.table(data, "params")
    gains_t = err.table(data, "gains")
    channel_t = err.table(data, "channel")

    base = _base_params(params_t, err, sided=kind == "teleoperator")
    if kind == "effector":
        order = _order(system_t, "order", err)
        if "channel" in data:
            raise err("channel", "applies to a teleoperator; an effector has no channel")
        for side in ("master", "slave"):
            if side in gains_t:
                raise err(
                    f"gains.{side}",
                    "an effector has one set of gains: put Kp, Kf, Kd in [gains]",
                )
        err.keys(gains_t, GAINS, "gains")
        gains = {g: err.number(gains_t, g, "gains") for g in gains_t}
        try:
            system: System = Effector(base, order)
        except (ParameterError, ModelError) as exc:
            raise err("params", str(exc)) from None
    else:
        m_order = _order(system_t, "master_order", err)
        s_order = _order(system_t, "slave_order", err)
        sides = {}
        for side in ("master", "slave"):
            over = params_t.get(side, {})
            if not isinstance(over, dict):
                raise err(f"params.{side}", "must be a table of Table 1 parameters")
            sides[side] = _override(base, over, f"params.{side}", err)
        for g in GAINS:
            if g in gains_t:
                raise err(
                    f"gains.{g}",
                    f"a teleoperator's gains are per side: put {g} in [gains.master] "
                    "and [gains.slave]",
                )
        err.keys(gains_t, ("master", "slave"), "gains")
        gains = {}
        for side in ("master", "slave"):
            t = err.table(gains_t, side, prefix="gains")
            err.keys(t, GAINS, f"gains.{side}")
            for g in t:
                gains[f"{side}.{g}"] = err.number(t, g, f"gains.{side}")
        to_slave, to_master = _channels(channel_t, err)
        try:
            system = Teleoperator(
                sides["master"], sides["slave"], m_order, s_order, to_slave, to_master
            )
        except (ParameterError, ModelError) as exc:
            raise err("params", str(exc)) from None

    locus = None
    if "locus" in data:
        lt = err.table(data, "locus")
        err.keys(lt, _LOCUS_KEYS, "locus")
        vary = lt.get("vary")
        if not isinstance(vary, str):
            raise err("locus.vary", f"must name a gain or parameter, got {vary!r}")
        bad = vary_problem(system, vary)
        if bad:
            raise err("locus.vary", bad)
        low = err.number(lt, "from", "locus", allow_inf=True) if "from" in lt else 0.0
        high = err.number(lt, "to", "locus", allow_inf=True) if "to" in lt else math.inf
        if not low < high:
            raise err("locus", f"needs from < to, got from = {low}, to = {high}")
        locus = LocusRequest(vary, low, high)
    design = data.get("design")
    if design is not None and not isinstance(design, dict):
        raise err("design", "must be a table")
    return Problem(source, title, system, gains, locus, design)


def vary_problem(system: System, vary: str) -> str | None:
    """What is wrong with ``vary`` as the quantity a locus varies, or ``None`` if nothing.

    Accepts what :func:`~teleop_design.analysis.path.path_along` accepts (see
    :func:`~teleop_design.analysis.path.vary_names`); the message suggests the closest name
    and says so when a side (``master.``, ``slave.``) was given for an effector.
    """
    names = vary_names(system)
    if vary in names:
        return None
    side, _, base = vary.rpartition(".")
    kind = "effector" if isinstance(system, Effector) else "teleoperator"
    if kind == "effector" and side in ("master", "slave") and base in names:
        return f"cannot vary {vary!r}: an effector has no master or slave side; use {base!r}"
    examples = "'master.Kp', 'slave.Ke', 'K4'" if kind == "teleoperator" else "'Kp', 'K4'"
    return (
        f"cannot vary {vary!r}: name a gain or a Table 1 parameter of this {kind} "
        f"({examples}, ...){suggest(vary, names)}"
    )


class _Err:
    """Builds :class:`ProblemFileError` for one file, with small validation helpers."""

    def __init__(self, source: str) -> None:
        self.source = source

    def __call__(self, key: str | None, message: str) -> ProblemFileError:
        return ProblemFileError(self.source, key, message)

    def keys(self, table: Mapping[str, Any], allowed: tuple[str, ...], prefix: str) -> None:
        for key in table:
            if key not in allowed:
                dotted = f"{prefix}.{key}" if prefix else key
                raise self(dotted, f"unknown key{suggest(key, allowed)} (allowed: {', '.join(allowed)})")

    def table(
        self, data: Mapping[str, Any], key: str, required: bool = False, prefix: str = ""
    ) -> dict[str, Any]:
        dotted = f"{prefix}.{key}" if prefix else key
        if key not in data:
            if required:
                raise self(dotted, "is missing")
            return {}
        value = data[key]
        if not isinstance(value, dict):
            raise self(dotted, f"must be a table, got {value!r}")
        return value

    def number(
        self, table: Mapping[str, Any], key: str, prefix: str, allow_inf: bool = False
    ) -> float:
        value = table[key]
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self(dotted, f"must be a number, got {value!r}")
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise self(dotted, f"must be finite, got {value!r}")
        return value


def _order(table: Mapping[str, Any], key: str, err: _Err) -> int:
    value = table.get(key, 5)
    if isinstance(value, bool) or value not in ORDERS:
        raise err(f"system.{key}", f"must be 5, 3 or 2, got {value!r}")
    return int(value)


def _base_params(table: Mapping[str, Any], err: _Err, sided: bool) -> Params:
    name = table.get("preset", "paper")
    if not isinstance(name, str) or name not in PRESETS:
        raise err(
            "params.preset",
            f"unknown preset {name!r}"
            + (suggest(name, PRESETS) if isinstance(name, str) else "")
            + f" (known: {', '.join(PRESETS)})",
        )
    allowed = ("preset", *PARAM_INFO) + (("master", "slave") if sided else ())
    err.keys(table, allowed, "params")
    flat = {k: v for k, v in table.items() if k in PARAM_INFO}
    return _override(preset(name), flat, "params", err)


def _override(base: Params, table: Mapping[str, Any], prefix: str, err: _Err) -> Params:
    err.keys(table, tuple(PARAM_INFO), prefix)
    values = {k: err.number(table, k, prefix) for k in table}
    for key, value in values.items():
        try:
            base = base.replace({key: value})
        except ParameterError as exc:
            raise err(f"{prefix}.{key}", str(exc)) from None
    return base


def _channels(table: Mapping[str, Any], err: _Err) -> tuple[Channel, Channel]:
    err.keys(table, _CHANNEL_KEYS, "channel")
    if not table:
        return Channel(), Channel()
    if "model" not in table:
        raise err("channel.model", f"is missing (one of {', '.join(CHANNEL_MODELS)})")
    model = table["model"]
    if model not in CHANNEL_MODELS:
        raise err(
            "channel.model",
            f"must be one of {', '.join(CHANNEL_MODELS)}, got {model!r}"
            + (suggest(model, CHANNEL_MODELS) if isinstance(model, str) else ""),
        )
    T = err.number(table, "T", "channel") if "T" in table else 0.0
    t_s = err.number(table, "T_to_slave", "channel") if "T_to_slave" in table else T
    t_m = err.number(table, "T_to_master", "channel") if "T_to_master" in table else T
    order = table.get("order", 3)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 10:
        raise err("channel.order", f"must be an integer from 1 to 10 (Padé order), got {order!r}")
    out = []
    for key, t in (("T_to_slave", t_s), ("T_to_master", t_m)):
        if t < 0:
            raise err(f"channel.{key if key in table else 'T'}", f"must be non-negative (s), got {t}")
        if model != "none" and t == 0 and "T" not in table and key not in table:
            raise err("channel.T", f"a '{model}' channel needs T (s), or {key} for this direction")
        try:
            out.append(Channel(model, t, order))
        except ModelError as exc:
            raise err("channel", str(exc)) from None
    return out[0], out[1]
