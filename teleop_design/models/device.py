"""One side's device: the plant the controller drives, with its ports named.

Every device gives the loop builders the same *port block*: inputs ``u`` (the actuator
command, the controller's output) and ``F_ext`` (the force on the interaction port: the
operator's on the master, the environment's on the slave), outputs ``x3`` (measured
position), ``v3`` (measured velocity, or the derivative of the measured position where the
device has no velocity sensor), ``F`` (measured force) and ``x5``, ``v5`` (position and
velocity of the interaction port). The names are those of the paper's Table 1 chain, where
``x3`` is the drive and ``x5`` the load; for any other device they mean the ports above.

Two kinds:

- :class:`Table1Device`: the paper's chain (amplifier, motor, reducer, drive, structure,
  load) of order 5, 3 or 2 from a :class:`~teleop_design.params.Params`;
- :class:`StateSpaceDevice`: the user's own linear model (matrices, a
  ``control.StateSpace`` or a ``control.TransferFunction``) with its signals named and the
  ports declared by :class:`Ports`.

The contact load (``Ke`` stiffness, ``B6`` damping, ``M6`` mass) attaches at the
interaction port; :meth:`Device.with_port_load` adds a spring and damper there (the
operator's hand on a master).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ModelError, ParameterError
from ..params import PARAM_INFO, Params, suggest
from ..ranges import PARAM_RANGES, ranges_checked
from .effector import effector_plant
from .lti import Block, Signal

__all__ = [
    "Device", "Table1Device", "StateSpaceDevice", "Ports", "PORTS", "PORT_UNITS",
    "LOAD_PARAMETERS", "as_device",
]

Array = NDArray[np.float64]

PORTS: tuple[str, ...] = (
    "command", "position", "velocity", "force",
    "interaction_force", "interaction_position", "interaction_velocity",
)
"""The ports a device declares; ``velocity``, ``force`` and ``interaction_velocity`` are
optional."""

PORT_UNITS: dict[str, str] = {
    "position": "m", "velocity": "m/s", "force": "N",
    "interaction_force": "N", "interaction_position": "m", "interaction_velocity": "m/s",
}
"""The SI unit each port's signal must have (the command's unit is the device's own)."""

LOAD_PARAMETERS: tuple[str, ...] = ("Ke", "B6", "M6")
"""The contact load at the interaction port: stiffness (N/m), damping (N·s/m), mass (kg)."""

_PORT_ROWS = ("x3", "v3", "F", "x5", "v5")
_COEFF_MIN, _COEFF_MAX = 1e-100, 1e100
"""Range of a model's nonzero coefficients in SI units (as for the Table 1 plant): outside it
products underflow to zero or overflow to infinity in float64."""
_PBH_TOL = 1e-9
"""Relative threshold of :meth:`StateSpaceDevice.unseen_modes`: a mode whose PBH matrix's
smallest singular value is below it (of the balanced model's norm) is unseen or unmoved; a
mode with a real part below it (of its modulus) is stable."""
_MAX_STATES = 200
"""Largest state dimension accepted: the analyses factor dense matrices of a few times it."""

VelocitySource = Literal["measured", "differentiated"]


class Device(ABC):
    """One side's plant with its ports (see the module's description).

    Subclasses give the port block and the values the controller law needs; the systems
    (:class:`~teleop_design.models.Effector`, :class:`~teleop_design.models.Teleoperator`)
    build their loops from these alone.
    """

    kind: str
    """``"table1"`` or ``"statespace"``."""

    @abstractmethod
    def plant(self) -> Block:
        """The port block: inputs ``u``, ``F_ext``; outputs ``x3, v3, F, x5, v5``."""

    @property
    @abstractmethod
    def Sp(self) -> float:
        """Position (and velocity) sensor gain, 1: the controller reads ``Sp x3``."""

    @property
    @abstractmethod
    def Sf(self) -> float:
        """Force sensor gain, 1: the controller reads ``Sf F``."""

    @property
    @abstractmethod
    def command_unit(self) -> str:
        """Unit of the actuator command (``"V"`` for Table 1)."""

    @property
    @abstractmethod
    def has_force_sensor(self) -> bool:
        """Whether the device measures a force (``Kf`` needs it)."""

    @property
    @abstractmethod
    def velocity_source(self) -> VelocitySource:
        """``"measured"`` (a sensor or a state) or ``"differentiated"`` (the controller
        differentiates the measured position)."""

    @property
    @abstractmethod
    def port_fixed(self) -> bool:
        """Whether the interaction port cannot move (Table 1 order 3: the load held still)."""

    @property
    @abstractmethod
    def parameter_names(self) -> tuple[str, ...]:
        """The parameters :meth:`with_parameters` can change (a locus can vary)."""

    @abstractmethod
    def parameter(self, name: str) -> float:
        """The value of parameter ``name`` (of :attr:`parameter_names`)."""

    @abstractmethod
    def with_parameters(self, values: Mapping[str, float]) -> Device:
        """The device with some parameters changed.

        Raises
        ------
        ParameterError
            An unknown name or a value outside its range (``key`` names it).
        """

    @abstractmethod
    def with_port_load(self, stiffness: float, damping: float) -> Device:
        """The device with a spring (N/m) and a damper (N·s/m) to ground added at its
        interaction port (the operator's hand on a master)."""

    @abstractmethod
    def describe(self) -> dict[str, Any]:
        """A JSON-ready description: ``model`` and what defines the device."""

    def in_contact(self, Ke: float, B6: float | None = None, M6: float | None = None) -> Device:
        """The device with its interaction port against an environment of stiffness ``Ke``
        (N/m) and, if given, damping ``B6`` (N·s/m) and mass ``M6`` (kg).

        Raises
        ------
        ParameterError
            A value outside its range (``key`` names it).
        """
        values = {"Ke": Ke}
        if B6 is not None:
            values["B6"] = B6
        if M6 is not None:
            values["M6"] = M6
        return self.with_parameters(values)

    @property
    def n_states(self) -> int:
        """Number of states of the port block."""
        return self.plant().n_states


# --------------------------------------------------------------------------- Table 1


@dataclass(frozen=True)
class Table1Device(Device):
    """The paper's effector chain (``docs/model.md``, section 1) as a device.

    Parameters
    ----------
    params
        Table 1 parameters (the contact load ``Ke``, ``B6``, ``M6`` among them).
    order
        5, 3 or 2 (full, slow load, rigid structure).
    """

    params: Params = field(default_factory=Params)
    order: int = 5
    kind = "table1"

    def __post_init__(self) -> None:
        if not isinstance(self.params, Params):
            raise ModelError(
                f"params must be a Params (teleop_design.params.preset()), got "
                f"{type(self.params).__name__}", key="params",
            )
        effector_plant(self.params, self.order)  # validate early

    def plant(self) -> Block:
        return effector_plant(self.params, self.order)

    @property
    def Sp(self) -> float:
        return self.params.Sp

    @property
    def Sf(self) -> float:
        return self.params.Sf

    @property
    def command_unit(self) -> str:
        return "V"

    @property
    def has_force_sensor(self) -> bool:
        return True

    @property
    def velocity_source(self) -> VelocitySource:
        return "measured"

    @property
    def port_fixed(self) -> bool:
        return self.order == 3

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(PARAM_INFO)

    def parameter(self, name: str) -> float:
        _check_name(name, self.parameter_names, "Table 1 parameter")
        return float(getattr(self.params, name))

    def with_parameters(self, values: Mapping[str, float]) -> Table1Device:
        for name in values:
            _check_name(name, self.parameter_names, "Table 1 parameter")
        return replace(self, params=self.params.replace(dict(values)))

    def with_port_load(self, stiffness: float, damping: float) -> Table1Device:
        # The load's spring and damper to ground are where a port load adds (K5 + Ke).
        p = self.params
        return replace(self, params=p.replace({"K5": p.K5 + stiffness, "B5": p.B5 + damping}))

    def describe(self) -> dict[str, Any]:
        return {"model": "table1", "order": self.order, "params": self.params.as_dict()}


# --------------------------------------------------------------------------- state space


@dataclass(frozen=True)
class Ports:
    """Which of a device's signals the controller and the environment use.

    Parameters
    ----------
    command
        The input the controller's output drives.
    position
        The measured position (m), read by ``Kp``.
    interaction_force
        The input where the operator (master) or the environment (slave) pushes, N.
    interaction_position
        The output: position of that point, m.
    velocity
        The measured velocity (m/s), read by ``Kd``; ``None``: the controller differentiates
        the measured position.
    force
        The measured force (N), read by ``Kf``; ``None``: no force sensor (``Kf`` invalid).
    interaction_velocity
        Velocity of the interaction point (m/s); ``None``: the derivative of its position.
    """

    command: str
    position: str
    interaction_force: str
    interaction_position: str
    velocity: str | None = None
    force: str | None = None
    interaction_velocity: str | None = None

    @classmethod
    def from_mapping(cls, ports: Mapping[str, Any]) -> Ports:
        """Ports from a mapping of port name to signal name.

        Raises
        ------
        ModelError
            An unknown port, a missing required one, or a name that is not a string
            (``key="ports.<port>"``).
        """
        if isinstance(ports, Ports):
            return ports
        if not isinstance(ports, Mapping):
            raise ModelError(
                f"ports must be a mapping of port names ({', '.join(PORTS)}) to signal names, "
                f"got {type(ports).__name__}", key="ports",
            )
        for name, value in ports.items():
            if name not in PORTS:
                raise ModelError(
                    f"unknown port {name!r}{suggest(str(name), PORTS)} (ports: {', '.join(PORTS)})",
                    key=f"ports.{name}",
                )
            if not isinstance(value, str) or not value:
                raise ModelError(
                    f"port {name} must name a signal of the model, got {value!r}",
                    key=f"ports.{name}",
                )
        for name in ("command", "position", "interaction_force", "interaction_position"):
            if name not in ports:
                raise ModelError(f"the device must declare its {name} port", key=f"ports.{name}")
        return cls(**dict(ports))

    def as_dict(self) -> dict[str, str]:
        """The declared ports, port name -> signal name."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not None}


@dataclass(frozen=True, eq=False)
class StateSpaceDevice(Device):
    """A device from the user's own linear model ``dx/dt = A x + B w``, ``y = C x + D w``.

    Parameters
    ----------
    A, B, C, D
        The model's matrices, SI units (``n x n``, ``n x inputs``, ``outputs x n``,
        ``outputs x inputs``; ``D=None`` is zero). Entries finite, each nonzero magnitude in
        ``[1e-100, 1e100]``; at most 200 states.
    inputs, outputs
        The signals' names, in the order of ``B``'s columns and ``C``'s rows.
    ports
        :class:`Ports` or a mapping ``{"command": "u", "position": "x", ...}``.
    units
        Signal name -> unit. Port signals default to their SI unit (:data:`PORT_UNITS`) and
        must have it; the command's default is ``"V"``.
    states
        State names (default ``x1 … xn``).
    Ke, B6, M6
        The contact load at the interaction port (N/m, N·s/m, kg), 0 by default.

    Notes
    -----
    The port block is formed exactly: ``x3 = C_position x``; without a velocity sensor
    ``v3 = C_position (A x + B w)``, the exact derivative (the position may then not feed
    through from the inputs); ``F`` is zero without a force sensor. The contact load closes
    ``F_port = F_e − Ke x_port − B6 v_port − M6 dv_port/dt`` on the model, which needs the
    port's position and velocity not to feed through from the inputs. Where the port force
    does not accelerate the port (a motion source: ``c_v b_F = 0``), a contact mass leaves the
    motion as the model has it and its inertial force ``−M6 dv_port/dt`` enters the port force
    (what a force sensor there reads); where the port force decelerates the port (``c_v b_F <
    0``, a negative mass: the force input's sign is wrong), a mass that cancels it is refused
    (``key="M6"``).

    Raises
    ------
    ModelError
        Wrong shapes, non-finite or out-of-range entries, unknown or repeated names, a port
        naming no signal of the right kind or unit, a position that cannot be differentiated
        (``key`` names the field at fault: ``"A"``, ``"ports.force"``, ``"units.x"``).
    """

    A: Array
    B: Array
    C: Array
    D: Array | None
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    ports: Ports
    units: Mapping[str, str] = field(default_factory=dict)
    states: tuple[str, ...] | None = None
    Ke: float = 0.0
    B6: float = 0.0
    M6: float = 0.0
    kind = "statespace"

    def __post_init__(self) -> None:
        A = _matrix(self.A, "A")
        n = A.shape[0]
        if A.shape != (n, n) or n == 0:
            raise ModelError(f"A must be a non-empty square matrix, got shape {A.shape}", key="A")
        if n > _MAX_STATES:
            raise ModelError(f"A has {n} states; at most {_MAX_STATES} are accepted", key="A")
        inputs = _names(self.inputs, "inputs")
        outputs = _names(self.outputs, "outputs")
        B = _matrix(self.B, "B")
        C = _matrix(self.C, "C")
        if B.shape != (n, len(inputs)):
            raise ModelError(
                f"B must be {n} x {len(inputs)} (states x inputs {list(inputs)}), got shape "
                f"{B.shape}", key="B")
        if C.shape != (len(outputs), n):
            raise ModelError(
                f"C must be {len(outputs)} x {n} (outputs {list(outputs)} x states), got shape "
                f"{C.shape}", key="C")
        D = np.zeros((len(outputs), len(inputs))) if self.D is None else _matrix(self.D, "D")
        if D.shape != (len(outputs), len(inputs)):
            raise ModelError(
                f"D must be {len(outputs)} x {len(inputs)} (outputs x inputs), got shape "
                f"{D.shape}", key="D")
        if set(inputs) & set(outputs):
            both = sorted(set(inputs) & set(outputs))[0]
            raise ModelError(f"{both!r} is both an input and an output", key="outputs")
        states = tuple(f"x{i + 1}" for i in range(n)) if self.states is None else _names(
            self.states, "states")
        if len(states) != n:
            raise ModelError(f"states names {len(states)} signals, A has {n}", key="states")
        ports = Ports.from_mapping(self.ports)
        units = _units(self.units, inputs + outputs, ports)
        for name, value in (("A", A), ("B", B), ("C", C), ("D", D)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "outputs", outputs)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "ports", ports)
        object.__setattr__(self, "units", units)
        for name in LOAD_PARAMETERS:
            object.__setattr__(self, name, _load_value(getattr(self, name), name))
        self._check_ports()
        self.plant()  # the contact and the differentiations are checked here

    # -- construction from python-control -------------------------------------------------

    @classmethod
    def from_control(
        cls,
        system: Any,
        ports: Ports | Mapping[str, str],
        *,
        units: Mapping[str, str] | None = None,
        inputs: Sequence[str] | None = None,
        outputs: Sequence[str] | None = None,
        **load: float,
    ) -> StateSpaceDevice:
        """A device from a ``control.StateSpace`` or ``control.TransferFunction``.

        A transfer function is realized minimally (:func:`~teleop_design.models.realize.
        minimal_realization`); every entry must be proper and have no common factor of its
        numerator and denominator. ``inputs``/``outputs`` default to the system's signal
        labels.

        Raises
        ------
        ModelError
            Not a python-control LTI system, a continuous-time one, improper or non-minimal
            entries, or any error of the matrices (see the class).
        """
        from .realize import realize_control

        A, B, C, D, in_labels, out_labels, state_labels = realize_control(system)
        return cls(
            A, B, C, D,
            inputs=tuple(inputs) if inputs is not None else in_labels,
            outputs=tuple(outputs) if outputs is not None else out_labels,
            ports=ports, units=dict(units or {}), states=state_labels, **load,
        )

    # -- the port block ---------------------------------------------------------------------

    def _check_ports(self) -> None:
        p = self.ports
        for port in ("command", "interaction_force"):
            name = getattr(p, port)
            if name not in self.inputs:
                where = "an output" if name in self.outputs else "no signal of the model"
                raise ModelError(
                    f"port {port} = {name!r} must be an input; it is {where}"
                    f"{suggest(name, self.inputs)} (inputs: {', '.join(self.inputs)})",
                    key=f"ports.{port}")
        if p.command == p.interaction_force:
            raise ModelError("the command and the interaction force must be different inputs",
                             key="ports.interaction_force")
        for port in ("position", "velocity", "force", "interaction_position",
                     "interaction_velocity"):
            name = getattr(p, port)
            if name is not None and name not in self.outputs:
                where = "an input" if name in self.inputs else "no signal of the model"
                raise ModelError(
                    f"port {port} = {name!r} must be an output; it is {where}"
                    f"{suggest(name, self.outputs)} (outputs: {', '.join(self.outputs)})",
                    key=f"ports.{port}")

    def _columns(self) -> tuple[Array, Array, Array, Array]:
        """``(b_u, b_F)`` and the D columns ``(d_u, d_F)`` of the command and the port force."""
        iu = self.inputs.index(self.ports.command)
        iF = self.inputs.index(self.ports.interaction_force)
        return self.B[:, iu], self.B[:, iF], self.D[:, iu], self.D[:, iF]

    def _row(self, port: str, derivative_of: str | None = None) -> tuple[Array, Array]:
        """``(c, [d_u, d_F])`` of a port's output, or the exact derivative of another."""
        bu, bF, du, dF = self._columns()
        name = getattr(self.ports, port)
        if name is not None:
            i = self.outputs.index(name)
            return self.C[i], np.array([du[i], dF[i]])
        base = getattr(self.ports, derivative_of)  # type: ignore[arg-type]
        i = self.outputs.index(base)
        others = [k for k, s in enumerate(self.inputs)
                  if s not in (self.ports.command, self.ports.interaction_force)]
        if du[i] or dF[i] or any(self.D[i, k] for k in others):
            raise ModelError(
                f"the {derivative_of} {base!r} feeds through from an input (D is nonzero in its "
                f"row): it cannot be differentiated for the {port}; declare a {port} port",
                key=f"ports.{port}")
        c = self.C[i]
        return c @ self.A, np.array([_dot(c, bu), _dot(c, bF)])

    def _open_block(self) -> Block:
        """The port block before the contact load: rows x3, v3, F, x5, v5."""
        bu, bF, _, _ = self._columns()
        n = self.A.shape[0]
        rows = [
            self._row("position"),
            self._row("velocity", "position"),
            self._row("force") if self.ports.force else (np.zeros(n), np.zeros(2)),
            self._row("interaction_position"),
            self._row("interaction_velocity", "interaction_position"),
        ]
        C = np.array([c for c, _ in rows])
        D = np.array([d for _, d in rows])
        return Block(
            np.eye(n), np.array(self.A), np.column_stack([bu, bF]), C, D,
            tuple(Signal(s, "") for s in self.states),
            (Signal("u", self.command_unit), Signal("F_ext", "N")),
            _port_signals(),
        )

    def plant(self) -> Block:
        P = self._open_block()
        Ke, B6, M6 = self.Ke, self.B6, self.M6
        if not (Ke or B6 or M6):
            return _checked(P)
        c5, d5 = P.C[3], P.D[3]
        cv, dv = P.C[4], P.D[4]
        if np.any(d5) or np.any(dv):
            raise ModelError(
                "the contact load needs the interaction port's position and velocity not to "
                "feed through from the inputs (their D rows are nonzero)", key="ports.interaction_position")
        bu, bF = P.B[:, 0], P.B[:, 1]
        # F_port = F_e − Ke x_p − B6 v_p − M6 dv_p/dt, dv_p/dt = cv (A x + bu u + bF F_port)
        # 1 / (cv·bF) is the model's mass at the port: the port's equation, scaled by it,
        # is (M_port + M6) dv_p/dt = …, singular where the masses cancel. cv·bF = 0 (the port
        # force does not accelerate the port: a motion source) is regular: the mass's force
        # −M6 dv_p/dt enters the port force, the motion is the model's.
        a = float(cv @ bF)
        g = 1.0 + M6 * a
        if not g > 1e-12:
            raise ModelError(
                f"a contact mass M6 = {M6:g} kg makes the port's equation singular: the port "
                f"force decelerates the model's port (its mass 1/(c_v·b_F) = {1.0 / a:.6g} kg is "
                "negative; check the sign of the interaction force input)", key="M6")
        fx = -(Ke * c5 + B6 * cv + M6 * (cv @ P.A)) / g
        fu = -M6 * float(cv @ bu) / g
        fe = 1.0 / g
        A = P.A + np.outer(bF, fx)
        B = np.column_stack([bu + bF * fu, bF * fe])
        C = P.C + np.outer(P.D[:, 1], fx)
        D = np.column_stack([P.D[:, 0] + P.D[:, 1] * fu, P.D[:, 1] * fe])
        return _checked(replace(P, A=A, B=B, C=C, D=D))

    # -- the controller's view --------------------------------------------------------------

    @property
    def Sp(self) -> float:
        return 1.0

    @property
    def Sf(self) -> float:
        return 1.0

    @property
    def command_unit(self) -> str:
        return self.units[self.ports.command]

    @property
    def has_force_sensor(self) -> bool:
        return self.ports.force is not None

    @property
    def velocity_source(self) -> VelocitySource:
        return "measured" if self.ports.velocity is not None else "differentiated"

    @property
    def port_fixed(self) -> bool:
        return False

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return LOAD_PARAMETERS

    def parameter(self, name: str) -> float:
        _check_name(name, self.parameter_names, "parameter of a state-space device")
        return float(getattr(self, name))

    def with_parameters(self, values: Mapping[str, float]) -> StateSpaceDevice:
        for name in values:
            _check_name(name, self.parameter_names, "parameter of a state-space device")
        return replace(self, **{k: float(v) for k, v in values.items()})

    def with_port_load(self, stiffness: float, damping: float) -> StateSpaceDevice:
        return replace(self, Ke=self.Ke + stiffness, B6=self.B6 + damping)

    def unseen_modes(self) -> tuple[complex, ...]:
        """Open-loop modes that are not asymptotically stable and that the controller cannot
        see (unobservable from the measured position, velocity and force) or cannot move
        (uncontrollable from the command), by the PBH rank test.

        The loop still closes and every analysis runs; such a mode stays where it is for every
        gain, so the closed loop cannot be made stable.
        """
        from scipy.linalg import matrix_balance

        P = self.plant()
        n = P.A.shape[0]
        meas = P.C[[0, 1, 2]] if self.has_force_sensor else P.C[[0, 1]]
        # PBH on the balanced model (A -> T⁻¹ A T), the measurement rows and the command
        # column each scaled to unit norm: the rank decisions do not depend on the units of
        # the states (an inductor's 1/L of 1e3 next to a position's 1).
        A, T = matrix_balance(P.A, permute=False, separate=True)
        t = T[0] if isinstance(T, tuple) else np.diag(T)
        meas = meas * t[None, :]
        bu = P.B[:, :1] / t[:, None]
        meas = meas[np.linalg.norm(meas, axis=1) > 0]
        meas = meas / np.linalg.norm(meas, axis=1, keepdims=True) if meas.size else meas
        nb = float(np.linalg.norm(bu))
        bu = bu / nb if nb > 0 else bu
        scale = max(float(np.linalg.norm(A, 2)), 1e-300)
        tol = _PBH_TOL * scale
        out = []
        for lam in np.linalg.eigvals(A):
            if lam.real < -_PBH_TOL * max(abs(lam), scale * 1e-6):
                continue
            M = A - lam * np.eye(n)
            seen = np.linalg.svd(np.vstack([M, meas]), compute_uv=False)[-1] > tol
            moved = np.linalg.svd(np.hstack([M, bu]), compute_uv=False)[-1] > tol
            if not (seen and moved):
                out.append(complex(lam))
        return tuple(out)

    def describe(self) -> dict[str, Any]:
        return {
            "model": "statespace",
            "states": len(self.states or ()),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "units": dict(self.units),
            "ports": self.ports.as_dict(),
            "velocity": self.velocity_source,
            "force_sensor": self.has_force_sensor,
            "load": {"Ke": self.Ke, "B6": self.B6, "M6": self.M6},
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StateSpaceDevice):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name))
            if f.name in ("A", "B", "C", "D") else getattr(self, f.name) == getattr(other, f.name)
            for f in fields(self)
        )

    __hash__ = object.__hash__


def as_device(value: Params | Device, order: int = 5, key: str = "device") -> Device:
    """``value`` as a :class:`Device`: a :class:`Params` is the Table 1 chain of ``order``.

    Raises
    ------
    ModelError
        Neither a Params nor a Device; a python-control system (say how to name its ports).
    """
    if isinstance(value, Device):
        return value
    if isinstance(value, Params):
        return Table1Device(value, order)
    if type(value).__module__.startswith("control"):
        raise ModelError(
            f"a python-control {type(value).__name__} needs its ports named: "
            "StateSpaceDevice.from_control(sys, ports={'command': ..., 'position': ..., "
            "'interaction_force': ..., 'interaction_position': ...})", key=key)
    raise ModelError(
        f"{key} must be Table 1 parameters (Params) or a device (StateSpaceDevice), got "
        f"{type(value).__name__}", key=key)


# --------------------------------------------------------------------------- helpers


def _dot(c: Array, b: Array) -> float:
    """``c · b``, zero where it is below the rounding of a realization, ``10 n ε ‖c‖ ‖b‖``:
    a realized transfer function's position (orthogonal transformations mix every entry) has
    ``C B`` of 1e-20 where the model's is exactly 0 (relative degree two), and the derivative
    must not feed through from the inputs then."""
    value = float(c @ b)
    if abs(value) <= 10 * c.size * np.finfo(float).eps * float(np.linalg.norm(c) * np.linalg.norm(b)):
        return 0.0
    return value


def _port_signals() -> tuple[Signal, ...]:
    units = {"x3": "m", "v3": "m/s", "F": "N", "x5": "m", "v5": "m/s"}
    return tuple(Signal(r, units[r]) for r in _PORT_ROWS)


def _checked(block: Block) -> Block:
    vals = np.concatenate([block.A.ravel(), block.B.ravel(), block.C.ravel(), block.D.ravel()])
    mag = np.abs(vals[vals != 0])
    if not np.all(np.isfinite(vals)) or np.any((mag < _COEFF_MIN) | (mag > _COEFF_MAX)):
        raise ModelError(
            f"the device's port model has coefficients out of [{_COEFF_MIN:.0e}, "
            f"{_COEFF_MAX:.0e}] (SI units), where float64 cannot compute its roots", key="A")
    return block


def _matrix(value: Any, key: str) -> Array:
    if isinstance(value, (str, bytes)) or value is None:
        raise ModelError(f"{key} must be a matrix of numbers, got {value!r}", key=key)
    try:
        rows = np.asarray(value, dtype=object)
    except (ValueError, TypeError):
        raise ModelError(f"{key} must be a rectangular matrix of numbers", key=key) from None
    if rows.ndim == 1 and rows.size == 0:
        rows = rows.reshape(0, 0)
    if rows.ndim != 2:
        raise ModelError(
            f"{key} must be a matrix (a list of rows of equal length), got "
            f"{rows.ndim} dimension{'s' if rows.ndim != 1 else ''}", key=key)
    for x in rows.ravel():
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            raise ModelError(f"{key} must hold real numbers, got {x!r}", key=key)
    try:
        M = np.array(rows, dtype=float)
    except OverflowError:
        raise ModelError(f"{key} holds an integer beyond float64", key=key) from None
    if not np.all(np.isfinite(M)):
        raise ModelError(f"{key} must hold finite numbers (it has inf or nan)", key=key)
    mag = np.abs(M[M != 0])
    if np.any((mag < _COEFF_MIN) | (mag > _COEFF_MAX)):
        bad = mag[(mag < _COEFF_MIN) | (mag > _COEFF_MAX)][0]
        raise ModelError(
            f"{key} has an entry of magnitude {bad:.3g}, outside [{_COEFF_MIN:.0e}, "
            f"{_COEFF_MAX:.0e}] (SI units), where float64 cannot compute the roots", key=key)
    return M


def _names(value: Any, key: str) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence):
        raise ModelError(f"{key} must be a list of signal names, got {value!r}", key=key)
    out = tuple(value)
    for s in out:
        if not isinstance(s, str) or not s.strip():
            raise ModelError(f"{key} must hold non-empty names, got {s!r}", key=key)
    if len(set(out)) != len(out):
        dup = next(s for s in out if out.count(s) > 1)
        raise ModelError(f"{key} names {dup!r} twice", key=key)
    return out


def _units(value: Any, signals: tuple[str, ...], ports: Ports) -> dict[str, str]:
    if not isinstance(value, Mapping):
        raise ModelError(f"units must be a mapping of signal name to unit, got {value!r}",
                         key="units")
    for name, unit in value.items():
        if name not in signals:
            raise ModelError(f"units names {name!r}, no signal of the model"
                             f"{suggest(str(name), signals)}", key=f"units.{name}")
        if not isinstance(unit, str):
            raise ModelError(f"the unit of {name} must be a string, got {unit!r}",
                             key=f"units.{name}")
    units = dict(value)
    for port, required in PORT_UNITS.items():
        name = getattr(ports, port)
        if name is None:
            continue
        unit = units.setdefault(name, required)
        if unit != required:
            raise ModelError(
                f"the {port} port {name!r} has unit {unit!r}; ports are in SI units: "
                f"{port} in {required}", key=f"units.{name}")
    units.setdefault(ports.command, "V")
    if not units[ports.command].strip():
        raise ModelError("the command needs a unit (V, A, N, ...)", key=f"units.{ports.command}")
    return units


def _load_value(value: Any, name: str) -> float:
    rng = PARAM_RANGES[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{name} must be a number ({rng.describe()}), got {value!r}",
                             key=name)
    try:
        v = float(value)
    except OverflowError:
        raise ParameterError(f"{name} is outside its range ({rng.describe()})", key=name) from None
    if not math.isfinite(v) or v < 0:
        raise ParameterError(f"{name} must be finite and non-negative, got {value!r}", key=name)
    if ranges_checked() and v not in rng:
        raise ParameterError(f"{name} = {v:g} is outside its range ({rng.describe()})", key=name)
    return v


def _check_name(name: str, known: tuple[str, ...], what: str) -> None:
    if name not in known:
        raise ParameterError(
            f"{name!r} is not a {what}{suggest(str(name), known)} (known: {', '.join(known)})",
            key=str(name))

