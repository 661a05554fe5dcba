"""A problem file's top level, ``[system]``, ``[params]``, ``[gains]``, ``[channel]`` and ``[locus]``.

The file's format and its errors are described in :mod:`teleop_design.problem_file`; the
``[design]`` table is read by :mod:`~teleop_design.problem_file.design_table`.
"""

from __future__ import annotations

import errno
import math
import os
import re
import stat
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.path import vary_names
from ..errors import ModelError, ParameterError, ProblemFileError, RequestError
from ..models.channel import CHANNEL_MODELS, Channel
from ..models.device import LOAD_PARAMETERS, Device, StateSpaceDevice
from ..models.digital import CONTROLLER_RANGES, VELOCITY_ESTIMATES, DigitalController
from ..models.effector import ORDERS
from ..models.system import GAINS, Effector, System, Teleoperator
from ..params import PARAM_INFO, PRESETS, Params, preset, suggest
from ..ranges import CHANNEL_RANGES, GAIN_RANGES, PARAM_RANGES, Range
from .design_table import parse_design

__all__ = [
    "MAX_FILE_BYTES", "Problem", "LocusRequest", "load_problem", "parse_problem", "vary_problem",
]

MAX_FILE_BYTES = 1 << 20
"""The largest problem file read, 1 MiB (a problem file is a few hundred bytes)."""

_TOP = ("title", "description", "system", "params", "gains", "channel", "controller", "locus",
        "design")
_CONTROLLER_KEYS = ("Ts", "compute_delay", "compute_delay_samples", "velocity", "velocity_cutoff")
_SYSTEM_KEYS = {
    "effector": ("kind", "order", "device"),
    "teleoperator": ("kind", "master_order", "slave_order", "master", "slave"),
}
_MODELS = ("table1", "statespace")
_TABLE1_KEYS = ("model", "order")
_STATESPACE_KEYS = ("model", "A", "B", "C", "D", "inputs", "outputs", "units", "states", "ports")
_DEVICE_FIELDS = ("A", "B", "C", "D", "inputs", "outputs", "units", "states", "ports")
"""The fields of a state-space device an error's ``key`` may name (``"ports.force"``)."""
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
        The raw ``[design]`` table, for the design tools, or ``None``. It is validated on
        loading (:func:`~teleop_design.problem_file.parse_design`).
    keys
        Where each value came from: the library's name (``"slave.Km"``, ``"master.Kp"``,
        ``"channel.T_to_slave"``) to the problem-file key that set it
        (``"params.slave.Km"``, ``"params.Km"`` for a shared value). See :meth:`file_key`.
    """

    source: str
    title: str
    system: System
    gains: Mapping[str, float]
    locus: LocusRequest | None = None
    design: Mapping[str, Any] | None = field(default=None)
    keys: Mapping[str, str] = field(default_factory=dict)

    def file_key(self, name: str | None) -> str | None:
        """The problem-file key of the input the library names ``name`` (an error's ``key``).

        ``"slave.Km"`` is ``params.slave.Km`` (or ``params.Km`` where the file sets it for both
        sides), ``"master.Kp"`` is ``gains.master.Kp``, ``"Km"`` of an effector is
        ``params.Km``, ``"channel.T"`` and ``"design.*"`` keys are themselves. ``None`` when
        ``name`` is ``None`` or no input of the file (a keyword argument such as ``"count"``).
        """
        return _map_key(self.keys, isinstance(self.system, Teleoperator), name)


def _map_key(keys: Mapping[str, str], tele: bool, name: str | None) -> str | None:
    if name is None:
        return None
    if name in keys:
        return keys[name]
    head = name
    while "." in head:  # "slave.ports.force": the file key of "slave.ports", and the rest
        head = head.rpartition(".")[0]
        if keys.get(head, "").startswith("system."):
            return keys[head] + name[len(head):]
    if name == "controller" or name.startswith(
            ("design.", "channel.", "params.", "gains.", "locus.", "system.", "controller.")):
        return name
    side, _, base = name.rpartition(".")
    if side in ("to_slave", "to_master") and tele:
        return keys.get(f"channel.T_{side}", "channel.T")
    if base in PARAM_INFO and (side in ("master", "slave") if tele else not side):
        return f"params.{name}"
    if base in GAINS and (side in ("master", "slave") if tele else not side):
        return f"gains.{name}"
    if base in GAINS and tele and not side:
        return "gains"
    return None


def load_problem(path: str | os.PathLike[str]) -> Problem:
    """Read and validate a problem file.

    Only a regular file of at most :data:`MAX_FILE_BYTES` is read (a FIFO, a device or a
    directory is refused before it is opened for reading, so nothing blocks), as UTF-8.

    Raises
    ------
    ProblemFileError
        ``path`` is not a path; the file is missing, not a regular file, too large,
        unreadable, not UTF-8, not TOML, or has an unknown key or a bad value.
    """
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ProblemFileError(
            repr(path), "path", f"must be a file path (str or os.PathLike), got {type(path).__name__}"
        )
    src = os.fspath(path)
    if not isinstance(src, str) or not src:
        raise ProblemFileError(repr(path), "path", "must be a non-empty file path")
    text = _read_text(src)
    if text.startswith("\ufeff"):  # a byte-order mark, as some editors write
        text = text[1:]
    return parse_problem(text, src, default_title=Path(src).stem)


def _read_text(src: str) -> str:
    """The text of the regular file ``src``, bounded by :data:`MAX_FILE_BYTES`."""
    try:
        st = os.stat(src)
    except FileNotFoundError:
        raise ProblemFileError(src, None, "no such file") from None
    except (OSError, ValueError) as exc:  # ValueError: an embedded NUL
        raise ProblemFileError(src, None, f"cannot be read ({_why(exc)})") from None
    if stat.S_ISDIR(st.st_mode):
        raise ProblemFileError(src, None, "is a directory, not a problem file")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else (
            "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else (
                "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file"))
        raise ProblemFileError(src, None, f"is {kind}, not a problem file (a regular TOML file)")
    if st.st_size > MAX_FILE_BYTES:
        raise ProblemFileError(
            src, None, f"is {st.st_size} bytes, larger than a problem file can be "
            f"({MAX_FILE_BYTES} bytes)",
        )
    try:
        # O_NONBLOCK: should the file be swapped for a FIFO after the check, opening it
        # still returns at once; fstat then refuses it.
        fd = os.open(src, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise ProblemFileError(src, None, f"cannot be read ({_why(exc)})") from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise ProblemFileError(src, None, "is not a regular file, not a problem file")
        chunks, size = [], 0
        while size <= MAX_FILE_BYTES:
            chunk = os.read(fd, MAX_FILE_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
    except OSError as exc:
        raise ProblemFileError(src, None, f"cannot be read ({_why(exc)})") from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > MAX_FILE_BYTES:
        raise ProblemFileError(
            src, None, f"is larger than a problem file can be ({MAX_FILE_BYTES} bytes)"
        )
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProblemFileError(
            src, None, f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


def _why(exc: BaseException) -> str:
    if isinstance(exc, OSError):
        return exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))
    return str(exc)


def _key_at(text: str, pattern: str) -> str | None:
    """The dotted key of the first line matching ``pattern`` (for the errors tomllib reports
    without a position): the table header above it and the key before its ``=``, or ``None``.
    An inline table's inner keys are not resolved: the key named is the one holding it."""
    table = ""
    for line in text.splitlines():
        head = re.match(r"\s*\[\[?\s*([^\[\]]+?)\s*\]\]?\s*(#.*)?$", line)
        if head:
            table = head.group(1).replace('"', "").replace(" ", "")
            continue
        if re.search(pattern, line):
            m = re.match(r"\s*([A-Za-z0-9_.\"' -]+?)\s*=", line)
            if not m:
                return table or None
            key = m.group(1).replace('"', "").replace("'", "").replace(" ", "")
            return f"{table}.{key}" if table else key
    return None


def parse_problem(text: str, source: str = "<string>", default_title: str = "problem") -> Problem:
    """Parse problem-file text (see the module docstring for the format).

    Raises
    ------
    ProblemFileError
        Malformed TOML, an unknown key or a bad value.
    """
    return _problem(_toml(text, source), source, default_title)


def problem_from_dict(data: Mapping[str, Any], source: str = "<dict>",
                      default_title: str = "problem") -> Problem:
    """A problem from a plain dict with the structure of a problem file's TOML.

    Tables are mappings, arrays lists or tuples, values ``str``, ``bool``, ``int`` or ``float``
    (numpy scalars too); every key and value is checked as in a file, the errors naming
    ``source`` and the dotted key.

    Raises
    ------
    ProblemFileError
        ``data`` is not a mapping, holds a value of another type, nests deeper than a
        problem file can, or has an unknown key or a bad value.
    """
    if not isinstance(data, Mapping):
        raise ProblemFileError(source, None, f"must be a mapping, got {type(data).__name__}")
    return _problem(_plain(data, source, ""), source, default_title)


_MAX_DEPTH = 16  # a problem file's tables nest three deep


def _plain(x: Any, source: str, key: str, depth: int = 0) -> Any:
    """``x`` with TOML's types only (dict, list, str, bool, int, float)."""
    if depth > _MAX_DEPTH:
        raise ProblemFileError(source, key or None, "nests too deeply for a problem file")
    if isinstance(x, Mapping):
        out = {}
        for k, v in x.items():
            if not isinstance(k, str):
                raise ProblemFileError(source, key or None, f"keys must be strings, got {k!r}")
            out[k] = _plain(v, source, f"{key}.{k}" if key else k, depth + 1)
        return out
    if isinstance(x, np.ndarray):  # a matrix of a state-space device
        x = x.tolist()
    if isinstance(x, (list, tuple)):
        return [_plain(v, source, key, depth + 1) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    if isinstance(x, str):
        return x
    raise ProblemFileError(source, key or None, f"must be a number, string, bool, array or "
                           f"table, got {type(x).__name__}")


def _problem(data: dict[str, Any], source: str, default_title: str) -> Problem:
    err = _Err(source)
    err.keys(data, _TOP, "")
    title = data.get("title", default_title)
    if not isinstance(title, str):
        raise err("title", f"must be a string, got {_short(title)}")
    for key in ("description",):
        if key in data and not isinstance(data[key], str):
            raise err(key, f"must be a string, got {_short(data[key])}")

    system_t = err.table(data, "system", required=True)
    kind = system_t.get("kind")
    if kind is None:
        raise err("system.kind", "is missing ('effector' or 'teleoperator')")
    if not isinstance(kind, str) or kind not in _SYSTEM_KEYS:
        raise err(
            "system.kind",
            f"must be 'effector' or 'teleoperator', got {_short(kind)}"
            + (suggest(kind, list(_SYSTEM_KEYS)) if isinstance(kind, str) else ""),
        )
    err.keys(system_t, _SYSTEM_KEYS[kind], "system")
    params_t = err.table(data, "params")
    gains_t = err.table(data, "gains")
    channel_t = err.table(data, "channel")

    base = _base_params(params_t, err, sided=kind == "teleoperator")
    system: System
    if kind == "effector":
        system, gains, keys = _effector(data, system_t, params_t, gains_t, base, err)
    else:
        system, gains, keys = _teleoperator(system_t, params_t, gains_t, channel_t, base, err)
    if "controller" in data:
        system = system.with_controller(_controller(err.table(data, "controller"), err))
    locus = _locus(err.table(data, "locus"), system, err) if "locus" in data else None
    design = data.get("design")
    if design is not None and not isinstance(design, dict):
        raise err("design", "must be a table")
    if design is not None:
        # validated here too, so that every command reports a bad [design] table alike
        parse_design(design, system, gains, source)
    return Problem(source, title, system, gains, locus, design, keys)


def _toml(text: str, source: str) -> dict[str, Any]:
    """The TOML document of ``text``, every failure of the reader a ProblemFileError."""
    if not isinstance(text, str):
        raise ProblemFileError(source, None, f"the text must be a str, got {type(text).__name__}")
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise ProblemFileError(
            source, _key_at(text, r"[\[{]\s*[\[{]\s*[\[{]\s*[\[{]"),
            "is not a problem file: arrays or tables nest too deeply",
        ) from None
    except ValueError as exc:  # TOMLDecodeError, and an integer of more than 4300 digits
        if not isinstance(exc, tomllib.TOMLDecodeError) and "digits" in str(exc):
            raise ProblemFileError(
                source, _key_at(text, r"\d{4300}"),
                "has an integer of more than 4300 digits (outside every range)",
            ) from None
        raise ProblemFileError(source, None, f"is not valid TOML: {' '.join(str(exc).split())}") from None
    return data


def _effector(data: Mapping[str, Any], system_t: Mapping[str, Any], params_t: Mapping[str, Any],
              gains_t: Mapping[str, Any], base: Params,
              err: _Err) -> tuple[System, dict[str, float], dict[str, str]]:
    """An effector problem's system, its gains, and its error keys mapped to file keys."""
    model, order, device_t = _side_model(system_t, "device", "order", "the device", err)
    if "channel" in data:
        raise err("channel", "applies to a teleoperator; an effector has no channel")
    for side in ("master", "slave"):
        if side in gains_t:
            raise err(
                f"gains.{side}",
                "an effector has one set of gains: put Kp, Kf, Kd in [gains]",
            )
    err.keys(gains_t, GAINS, "gains")
    gains = {g: err.number(gains_t, g, "gains", rng=GAIN_RANGES[g]) for g in gains_t}
    keys = {k: f"params.{k}" for k in params_t if k in PARAM_INFO}
    keys.update({g: f"gains.{g}" for g in GAINS})
    params: Params | Device = base
    if model == "statespace":
        _only_load(params_t, "params", "the device", err)
        keys.update({f: f"system.device.{f}" for f in _DEVICE_FIELDS})
        params = _statespace(device_t, "system.device", base, keys, err)
    try:
        system = Effector(params, order)
    except (ParameterError, ModelError) as exc:
        raise err(_map_key(keys, False, exc.key) or "params", str(exc)) from None
    _check_force_sensors(system, gains, err)
    return system, gains, keys


def _teleoperator(system_t: Mapping[str, Any], params_t: Mapping[str, Any],
                  gains_t: Mapping[str, Any], channel_t: Mapping[str, Any], base: Params,
                  err: _Err) -> tuple[System, dict[str, float], dict[str, str]]:
    """A teleoperator problem's system, its gains, and its error keys mapped to file keys."""
    models, orders, tables = {}, {}, {}
    for side in ("master", "slave"):
        models[side], orders[side], tables[side] = _side_model(
            system_t, side, f"{side}_order", f"the {side}", err)
    sides: dict[str, Params | Device] = {}
    for side in ("master", "slave"):
        over = params_t.get(side, {})
        if not isinstance(over, dict):
            what = "Table 1 parameters" if models[side] == "table1" else "Ke, B6, M6"
            raise err(f"params.{side}", f"must be a table of {what}")
        if models[side] == "statespace":
            other = "slave" if side == "master" else "master"
            hint = (f" (a value in [params] applies to both sides: put it in [params.{other}])"
                    if models[other] == "table1" else "")
            _only_load(params_t, "params", f"the {side}", err, hint)
            _only_load(over, f"params.{side}", f"the {side}", err)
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
            gains[f"{side}.{g}"] = err.number(t, g, f"gains.{side}", rng=GAIN_RANGES[g])
    to_slave, to_master = _channels(channel_t, err)
    keys = {}
    for side in ("master", "slave"):
        over = params_t.get(side, {})
        for k in PARAM_INFO:
            if k in over:
                keys[f"{side}.{k}"] = f"params.{side}.{k}"
            elif k in params_t:
                keys[f"{side}.{k}"] = f"params.{k}"
        keys.update({f"{side}.{g}": f"gains.{side}.{g}" for g in GAINS})
    for direction in ("to_slave", "to_master"):
        ch = f"channel.T_{direction}" if f"T_{direction}" in channel_t else "channel.T"
        keys[f"channel.T_{direction}"] = keys[f"{direction}.T"] = ch
    for side in ("master", "slave"):
        if models[side] == "statespace":
            keys.update({f"{side}.{f}": f"system.{side}.{f}" for f in _DEVICE_FIELDS})
            side_keys = {k.partition(".")[2]: v for k, v in keys.items()
                         if k.startswith(side + ".")}
            sides[side] = _statespace(tables[side], f"system.{side}", sides[side],  # type: ignore[arg-type]
                                      side_keys, err)
    try:
        system = Teleoperator(
            sides["master"], sides["slave"], orders["master"], orders["slave"], to_slave,
            to_master,
        )
    except (ParameterError, ModelError) as exc:
        raise err(_map_key(keys, True, exc.key) or "params", str(exc)) from None
    _check_force_sensors(system, gains, err)
    return system, gains, keys


def _side_model(system_t: Mapping[str, Any], name: str, order_key: str, who: str,
                err: _Err) -> tuple[str, int, dict[str, Any]]:
    """``(model, order, table)`` of the device table ``[system.<name>]`` (absent: Table 1 of
    ``system.<order_key>``, default 5); an order given twice must agree."""
    prefix = f"system.{name}"
    t = err.table(system_t, name, prefix="system")
    model = t.get("model", "table1")
    if not isinstance(model, str) or model not in _MODELS:
        raise err(
            f"{prefix}.model",
            f"must be 'table1' or 'statespace', got {_short(model)}"
            + (suggest(model, _MODELS) if isinstance(model, str) else ""),
        )
    if model == "table1":
        err.keys(t, _TABLE1_KEYS, prefix)
        order = _order(system_t, order_key, err)
        if "order" in t:
            own = _order(t, "order", err, prefix)
            if order_key in system_t and own != order:
                raise err(f"{prefix}.order", f"is {own}, but system.{order_key} is {order}: "
                                             "give the order once")
            order = own
        return model, order, t
    if "order" in t:
        raise err(f"{prefix}.order", "applies to a Table 1 device; a statespace device has the "
                                     "order of its A")
    err.keys(t, _STATESPACE_KEYS, prefix)
    if order_key in system_t:
        raise err(f"system.{order_key}", f"applies to a Table 1 device; {who} is a statespace "
                                         f"device ({prefix}.model), of its own order")
    return model, 5, t


def _only_load(table: Mapping[str, Any], prefix: str, who: str, err: _Err, hint: str = "") -> None:
    """Refuse a Table 1 parameter other than the contact load for a state-space device."""
    for k in table:
        if k in PARAM_INFO and k not in LOAD_PARAMETERS:
            raise err(f"{prefix}.{k}", f"{who} is a statespace device; its parameters are "
                                       f"{', '.join(LOAD_PARAMETERS)}{hint}")


def _statespace(t: Mapping[str, Any], prefix: str, params: Params, keys: Mapping[str, str],
                err: _Err) -> StateSpaceDevice:
    """The state-space device of table ``t`` (at ``prefix``) with the contact load of
    ``params``; an error of the device names the file key (``keys`` maps ``Ke`` to it)."""
    for k in ("A", "B", "C", "inputs", "outputs"):
        if k not in t:
            raise err(f"{prefix}.{k}", "is missing (a statespace device needs A, B, C, inputs, "
                                       "outputs and a ports table)")
    if "ports" not in t:
        raise err(f"{prefix}.ports", f"is missing: a [{prefix}.ports] table naming the command, "
                                     "position, interaction_force and interaction_position "
                                     "signals")
    for k in ("ports", "units"):
        if k in t and not isinstance(t[k], dict):
            raise err(f"{prefix}.{k}", f"must be a table of signal names, got {_short(t[k])}")
    try:
        return StateSpaceDevice(
            t["A"], t["B"], t["C"], t.get("D"), inputs=t["inputs"], outputs=t["outputs"],
            ports=t["ports"], units=t.get("units", {}), states=t.get("states"),
            **{k: getattr(params, k) for k in LOAD_PARAMETERS},
        )
    except (ParameterError, ModelError) as exc:
        if exc.key in LOAD_PARAMETERS:
            key = keys.get(exc.key) or "params"
        else:
            key = f"{prefix}.{exc.key}" if exc.key else prefix
        raise err(key, str(exc)) from None


def _check_force_sensors(system: System, gains: Mapping[str, float], err: _Err) -> None:
    """Refuse a nonzero ``Kf`` on a device that declares no force sensor."""
    if isinstance(system, Effector):
        sides = [("", system.device, "gains.Kf", "system.device")]
    else:
        sides = [(f"{s}.", system.device(s), f"gains.{s}.Kf", f"system.{s}") for s in
                 ("master", "slave")]
    for side, dev, key, table in sides:
        value = gains.get(f"{side}Kf", 0.0)
        if value and not dev.has_force_sensor:
            who = f"the {side[:-1]}" if side else "the device"
            raise err(key, f"Kf = {value:g} needs a force sensor, and {who} declares no "
                           f"force port ({table}.ports.force)")


def _locus(lt: Mapping[str, Any], system: System, err: _Err) -> LocusRequest:
    """The ``[locus]`` table: what to vary, checked against the system, and its range."""
    err.keys(lt, _LOCUS_KEYS, "locus")
    vary = lt.get("vary")
    if not isinstance(vary, str):
        raise err("locus.vary", f"must name a gain or parameter, got {_short(vary)}")
    bad = vary_problem(system, vary)
    if bad:
        raise err("locus.vary", bad)
    low = err.number(lt, "from", "locus", allow_inf=True) if "from" in lt else 0.0
    high = err.number(lt, "to", "locus", allow_inf=True) if "to" in lt else math.inf
    for end, x in (("from", low), ("to", high)):
        bad = locus_end_problem(vary, x)
        if bad:
            raise err(f"locus.{end}", bad)
    if not low < high:
        raise err("locus", f"needs from < to, got from = {low}, to = {high}")
    return LocusRequest(vary, low, high)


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
    devices = ({"": system.device} if isinstance(system, Effector) else
               {s: system.device(s) for s in ("master", "slave")})
    named = [side] if side in devices else (list(devices) if not side else [])
    # a Table 1 name on a state-space side
    for s in named:
        dev = devices[s]
        if base in PARAM_INFO and base not in dev.parameter_names:
            who = f"the {s}" if s else "the device"
            return (f"cannot vary {vary!r}: {who} is a {dev.kind} device; its parameters are "
                    f"{', '.join(dev.parameter_names)}")
    examples = "'master.Kp', 'slave.Ke', 'K4'" if kind == "teleoperator" else "'Kp', 'K4'"
    return (
        f"cannot vary {vary!r}: name a gain or a Table 1 parameter of this {kind} "
        f"({examples}, ...){suggest(vary, names)}"
    )


def locus_end_problem(vary: str, x: float) -> str | None:
    """What is wrong with ``x`` as a finite end of a locus along ``vary``, or ``None``.

    A finite end must lie within the accepted range of the gain or parameter
    (:mod:`teleop_design.ranges`) in magnitude; ``inf`` is the unbounded end.
    """
    base = vary.rpartition(".")[2]
    rng = GAIN_RANGES.get(base) or PARAM_RANGES.get(base)
    if rng is None or not math.isfinite(x) or abs(x) <= max(abs(rng.low), abs(rng.high)):
        return None
    return f"{x:g} is outside the range of {base} ({rng.describe()}); use inf for an unbounded end"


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
            raise self(dotted, f"must be a table, got {_short(value)}")
        return value

    def number(
        self, table: Mapping[str, Any], key: str, prefix: str, allow_inf: bool = False,
        rng: Range | None = None,
    ) -> float:
        """``table[key]`` as a float: a number, finite (unless ``allow_inf``), within ``rng``."""
        value = table[key]
        dotted = f"{prefix}.{key}" if prefix else key
        within = f" ({rng.describe()})" if rng is not None else ""
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self(dotted, f"must be a number{within}, got {_short(value)}")
        try:
            value = float(value)
        except OverflowError:  # an integer beyond float64
            raise self(
                dotted, f"is outside its range{within}: an integer of {len(str(abs(value)))} digits"
            ) from None
        if math.isnan(value) or (math.isinf(value) and not allow_inf):
            raise self(dotted, f"must be finite{within}, got {value!r}")
        if rng is not None and math.isfinite(value) and value not in rng:
            if value < 0 <= rng.low:
                word = "non-negative" if rng.low == 0 or rng.zero else "positive"
                raise self(dotted, f"must be {word}{within}, got {value:g}")
            if value == 0:
                raise self(dotted, f"must be positive{within}, got 0")
            raise self(dotted, f"is outside its range{within}, got {value:g}")
        return value


def _short(value: object) -> str:
    """``repr(value)``, cut to 60 characters (a value may be a huge nested array)."""
    try:
        text = repr(value)
    except RecursionError:  # pragma: no cover - tomllib refuses such nesting first
        text = f"a deeply nested {type(value).__name__}"
    return text if len(text) <= 60 else text[:57] + "..."


def _order(table: Mapping[str, Any], key: str, err: _Err, prefix: str = "system") -> int:
    value = table.get(key, 5)
    if isinstance(value, bool) or value not in ORDERS:
        raise err(f"{prefix}.{key}", f"must be 5, 3 or 2, got {_short(value)}")
    return int(value)


def _base_params(table: Mapping[str, Any], err: _Err, sided: bool) -> Params:
    name = table.get("preset", "paper")
    if not isinstance(name, str) or name not in PRESETS:
        raise err(
            "params.preset",
            f"unknown preset {_short(name)}"
            + (suggest(name, PRESETS) if isinstance(name, str) else "")
            + f" (known: {', '.join(PRESETS)})",
        )
    allowed = ("preset", *PARAM_INFO) + (("master", "slave") if sided else ())
    err.keys(table, allowed, "params")
    flat = {k: v for k, v in table.items() if k in PARAM_INFO}
    return _override(preset(name), flat, "params", err)


def _override(base: Params, table: Mapping[str, Any], prefix: str, err: _Err) -> Params:
    err.keys(table, tuple(PARAM_INFO), prefix)
    values = {k: err.number(table, k, prefix, rng=PARAM_RANGES[k]) for k in table}
    for key, value in values.items():
        try:
            base = base.replace({key: value})
        except ParameterError as exc:
            raise err(f"{prefix}.{key}", str(exc)) from None
    return base


def _controller(table: Mapping[str, Any], err: _Err) -> DigitalController:
    """The ``[controller]`` table: a digital controller (``docs/digital.md``)."""
    err.keys(table, _CONTROLLER_KEYS, "controller")
    if "Ts" not in table:
        raise err("controller.Ts", "is missing (the sample period, s)")
    Ts = err.number(table, "Ts", "controller", rng=CONTROLLER_RANGES["Ts"])
    if "compute_delay" in table and "compute_delay_samples" in table:
        raise err("controller.compute_delay_samples",
                  "give the computation delay once: compute_delay (s) or compute_delay_samples")
    tc = 0.0
    if "compute_delay" in table:
        tc = err.number(table, "compute_delay", "controller",
                        rng=Range(0.0, Ts, "s"))
    elif "compute_delay_samples" in table:
        tc = err.number(table, "compute_delay_samples", "controller",
                        rng=Range(0.0, 1.0, "samples")) * Ts
    velocity = table.get("velocity", "difference")
    if not isinstance(velocity, str) or velocity not in VELOCITY_ESTIMATES:
        raise err("controller.velocity",
                  f"must be one of {', '.join(VELOCITY_ESTIMATES)}, got {_short(velocity)}"
                  + (suggest(velocity, VELOCITY_ESTIMATES) if isinstance(velocity, str) else ""))
    cutoff = None
    if "velocity_cutoff" in table:
        if velocity != "filtered":
            raise err("controller.velocity_cutoff",
                      f"applies to velocity = 'filtered', not {velocity!r}")
        cutoff = err.number(table, "velocity_cutoff", "controller",
                            rng=CONTROLLER_RANGES["velocity_cutoff"])
    elif velocity == "filtered":
        raise err("controller.velocity_cutoff",
                  "is missing: velocity = 'filtered' needs the filter's cutoff (rad/s)")
    try:
        return DigitalController(Ts, tc, velocity, cutoff)  # type: ignore[arg-type]
    except RequestError as exc:  # pragma: no cover - every value was checked above
        raise err(exc.key or "controller", str(exc)) from None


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
            f"must be one of {', '.join(CHANNEL_MODELS)}, got {_short(model)}"
            + (suggest(model, CHANNEL_MODELS) if isinstance(model, str) else ""),
        )
    rng = CHANNEL_RANGES["T"]
    T = err.number(table, "T", "channel", rng=rng) if "T" in table else 0.0
    t_s = err.number(table, "T_to_slave", "channel", rng=rng) if "T_to_slave" in table else T
    t_m = err.number(table, "T_to_master", "channel", rng=rng) if "T_to_master" in table else T
    order = table.get("order", 3)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 10:
        raise err("channel.order", f"must be an integer from 1 to 10 (Padé order), got {_short(order)}")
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
