"""The two systems a user analyses: one effector, or a master–slave teleoperator.

Both are frozen specifications (parameters, orders, channels) that build their open-loop
plant and close it with the gains, giving a :class:`~teleop_design.models.ClosedLoop`
affine in every gain. Gains are named ``Kp``, ``Kf``, ``Kd`` for an effector and
``master.Kp``, ``slave.Kf``, … for a teleoperator.

The control law of each side (``docs/model.md``)::

    u = Kp (x_d − Sp x3) + Kd (v_d − Sp v3) − Kf Sf F

For the teleoperator, ``x_d`` is the other side's measured drive position ``Sp x3`` passed
through the channel, and ``v_d`` its time derivative (symmetric position–position control).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ModelError, ParameterError, RequestError
from ..params import Params
from .channel import Channel
from .closed_loop import GAIN_PER, ClosedLoop, DelayedTerm, LoopPlant, close_loop
from .device import Device, Table1Device, as_device
from .digital import DigitalController, SampledLoop, sample_loop
from .lti import Block, Signal

__all__ = ["Effector", "Teleoperator", "System", "GAINS", "CHANNELS", "as_loop", "gain_unit"]

GAINS: tuple[str, ...] = ("Kp", "Kf", "Kd")
"""The gains of one side: position (V/m), force (V/N), velocity (V·s/m)."""
GAIN_UNITS: dict[str, str] = {"Kp": "V/m", "Kf": "V/N", "Kd": "V·s/m"}
"""Unit of each gain."""

CHANNELS: tuple[str, ...] = ("to_slave", "to_master")
"""The teleoperator's two channels: master -> slave and slave -> master."""

_ROW = {"x3": 0, "v3": 1, "F": 2, "x5": 3, "v5": 4}


def _stored(old: Params | Device, new: Device) -> Params | Device:
    """How a changed device is stored: Table 1 parameters stay a :class:`Params`."""
    if isinstance(old, Params) and isinstance(new, Table1Device):
        return new.params
    return new


def _gain_unit(device: Device, name: str) -> str:
    per = GAIN_PER.get(name.rpartition(".")[2])
    if per is None:
        raise RequestError(f"{name!r} is not a gain", key=name)
    return device.command_unit + per


def _check_sensors(devices: Mapping[str, Device], gains: Mapping[str, float]) -> None:
    """Refuse a gain that reads a sensor the device does not have (``Kf`` without force)."""
    for side, dev in devices.items():
        if dev.has_force_sensor:
            continue
        name = f"{side}.Kf" if side else "Kf"
        value = gains.get(name) if isinstance(gains, Mapping) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value != 0:
            where = f"the {side} device" if side else "the device"
            raise RequestError(
                f"{name} = {value:g} needs a force sensor, and {where} declares no force "
                "port (ports.force)", key=name)


@dataclass(frozen=True)
class Effector:
    """One effector under its own position, velocity and force feedback.

    Parameters
    ----------
    params
        Table 1 parameters (the paper's chain of ``order``), or any
        :class:`~teleop_design.models.Device` (a :class:`StateSpaceDevice` of the user's
        own model).
    order
        5, 3 or 2 for Table 1 parameters; a device has its own model (``order`` stays 5).

    controller
        A :class:`~teleop_design.models.DigitalController` running the law at its sample
        period, or ``None`` (the default) for the continuous controller.

    Exogenous inputs: ``x_d`` (m), ``v_d`` (m/s), ``F_ext`` (N, on the interaction port).
    Outputs: ``x3``, ``v3`` (measured position and velocity), ``F`` (measured force), ``x5``,
    ``v5`` (interaction port).
    """

    params: Params | Device = field(default_factory=Params)
    order: int = 5
    controller: DigitalController | None = None

    def __post_init__(self) -> None:
        if isinstance(self.params, Device) and self.order != 5:
            raise ModelError(
                "order applies to Table 1 parameters; a device has its own model", key="order")
        as_device(self.params, self.order, key="params")  # validate early
        _check_controller(self.controller)

    @property
    def digital(self) -> bool:
        """Whether a digital controller runs the law."""
        return self.controller is not None

    def with_controller(self, controller: DigitalController | None) -> Effector:
        """The effector with its law run by ``controller`` (``None``: continuous)."""
        return replace(self, controller=controller)

    def sampled_loop(self, gains: Mapping[str, float] | None = None) -> SampledLoop:
        """The sampled-data loop under the digital controller (:mod:`~teleop_design.models.digital`).

        Raises
        ------
        RequestError
            The effector has no digital controller (``key="controller"``), or a bad gain.
        """
        _check_sensors({"": self.device}, gains or {})
        return sample_loop(self.loop_plant(), _needs_controller(self.controller), gains or {})

    @property
    def device(self) -> Device:
        """The effector's device (Table 1 parameters as a :class:`Table1Device`)."""
        return as_device(self.params, self.order, key="params")

    @property
    def gain_names(self) -> tuple[str, ...]:
        """``("Kp", "Kf", "Kd")``."""
        return GAINS

    def gain_unit(self, name: str) -> str:
        """The unit of gain ``name`` (``"V/m"`` for ``Kp`` of a Table 1 effector)."""
        return _gain_unit(self.device, name)

    def plant(self) -> Block:
        """The open-loop effector block (the device's port block)."""
        return self.device.plant()

    def loop_plant(self) -> LoopPlant:
        """The open loop with its controller structure."""
        dev = self.device
        P = dev.plant()
        n = P.n_states
        # Measurements y = [x_d, v_d, x3, v3, F]; exogenous w = [x_d, v_d, F_ext].
        Cy = np.vstack([np.zeros((2, n)), P.C[[0, 1, 2]]])
        Dyu = np.vstack([np.zeros((2, 1)), P.D[[0, 1, 2], :1]])
        Dyw = np.zeros((5, 3))
        Dyw[0, 0] = Dyw[1, 1] = 1.0
        Dyw[2:, 2] = P.D[[0, 1, 2], 1]
        structure = {
            "Kp": np.array([[1.0, 0.0, -dev.Sp, 0.0, 0.0]]),
            "Kd": np.array([[0.0, 1.0, 0.0, -dev.Sp, 0.0]]),
            "Kf": np.array([[0.0, 0.0, 0.0, 0.0, -dev.Sf]]),
        }
        return LoopPlant(
            A=P.A,
            Bu=P.B[:, :1],
            Bw=np.hstack([np.zeros((n, 2)), P.B[:, 1:]]),
            Cy=Cy,
            Dyu=Dyu,
            Dyw=Dyw,
            Cz=P.C,
            Dzu=P.D[:, :1],
            Dzw=np.hstack([np.zeros((5, 2)), P.D[:, 1:]]),
            Cy_delayed=(),
            structure=structure,
            states=P.states,
            controls=(Signal("u", dev.command_unit),),
            inputs=(Signal("x_d", "m"), Signal("v_d", "m/s"), Signal("F_ext", "N")),
            outputs=P.outputs,
            velocity_rows={3: 2},  # v3 from x3; v_d is the reference's own
            measurements=("x_d", "v_d", "x3", "v3", "F"),
        )

    def closed_loop(self, gains: Mapping[str, float] | None = None) -> ClosedLoop:
        """Close the loop with the given gains (missing ones are 0).

        Raises
        ------
        RequestError
            A nonzero ``Kf`` on a device without a force sensor (``key="Kf"``), or a bad gain.
        """
        _check_sensors({"": self.device}, gains or {})
        return close_loop(self.loop_plant(), gains or {})

    def with_parameters(self, values: Mapping[str, float]) -> Effector:
        """The effector with device parameters changed (Table 1 names, or ``Ke``, ``B6``,
        ``M6`` of a state-space device's contact load).

        Raises
        ------
        ParameterError
            An unknown name or a value outside its range (``key`` names it).
        """
        return replace(self, params=_stored(self.params, self.device.with_parameters(values)))

    def in_contact(self, Ke: float, B6: float | None = None, M6: float | None = None) -> Effector:
        """The effector with its interaction port in contact with an environment of
        stiffness ``Ke`` (N/m) and, if given, damping ``B6`` (N·s/m) and mass ``M6`` (kg);
        every other parameter as it is.

        Raises
        ------
        ParameterError
            A value outside its range (``key`` names it).
        """
        return replace(self, params=_stored(self.params, self.device.in_contact(Ke, B6, M6)))


@dataclass(frozen=True)
class Teleoperator:
    """Master and slave effectors under symmetric position–position control.

    Parameters
    ----------
    master, slave
        Each side: Table 1 parameters (the paper's chain), or any
        :class:`~teleop_design.models.Device` (a :class:`StateSpaceDevice` of the user's own
        model); the sides may differ in kind.
    master_order, slave_order
        Effector orders (5, 3 or 2) of a side given as Table 1 parameters.
    to_slave, to_master
        The channel from master to slave (carrying the master's position) and back.
    controller
        A :class:`~teleop_design.models.DigitalController` running both sides' law at its
        sample period (a channel's exact delay then delays the part of a command made from
        the other side's samples), or ``None`` (the default) for the continuous controller.

    Exogenous inputs: ``F_h`` (operator force on the master's interaction port, the handle,
    N) and ``F_e`` (external force on the slave's interaction port, N). Outputs: ``x_h``,
    ``v_h`` (handle), ``x_e``, ``v_e`` (slave's port), ``master.x3``, ``slave.x3`` (measured
    positions), ``master.F``, ``slave.F`` (measured forces).
    """

    master: Params | Device = field(default_factory=Params)
    slave: Params | Device = field(default_factory=Params)
    master_order: int = 5
    slave_order: int = 5
    to_slave: Channel = field(default_factory=Channel)
    to_master: Channel = field(default_factory=Channel)
    controller: DigitalController | None = None

    def __post_init__(self) -> None:
        _check_controller(self.controller)
        for side, order in (("master", self.master_order), ("slave", self.slave_order)):
            value = getattr(self, side)
            if isinstance(value, Device) and order != 5:
                raise ModelError(
                    f"{side}_order applies to Table 1 parameters; the {side} device has its "
                    "own model", key=f"{side}_order")
            try:
                as_device(value, order, key=side)
            except (ParameterError, ModelError) as exc:
                key = f"{side}_order" if exc.key == "order" else (
                    f"{side}.{exc.key}" if exc.key and exc.key != side else side
                )
                raise type(exc)(f"{side}: {exc}", key=key) from None
        for direction in ("to_slave", "to_master"):
            ch = getattr(self, direction)
            if not isinstance(ch, Channel):
                raise ModelError(
                    f"{direction} must be a Channel, got {type(ch).__name__}", key=direction
                )
            r = ch.realization()
            mag = np.abs(np.concatenate([r.A.ravel(), r.B.ravel()]))
            mag = mag[mag != 0]
            if mag.size and not (np.min(mag) >= 1e-100 and np.max(mag) <= 1e100):
                raise ModelError(
                    f"{direction}: a {ch.model} channel with T = {ch.T:.3g} s has coefficients "
                    f"out of [1e-100, 1e+100] 1/s, where float64 cannot compute the loop's roots",
                    key="channel.T",
                )

    @property
    def gain_names(self) -> tuple[str, ...]:
        """``master.Kp``, ``master.Kf``, …, ``slave.Kd``."""
        return tuple(f"{side}.{g}" for side in ("master", "slave") for g in GAINS)

    def device(self, side: str) -> Device:
        """The device of ``"master"`` or ``"slave"`` (Table 1 parameters as a
        :class:`Table1Device`)."""
        if side not in ("master", "slave"):
            raise ModelError(f"side must be 'master' or 'slave', got {side!r}")
        return as_device(getattr(self, side), getattr(self, f"{side}_order"), key=side)

    def side_params(self, side: str) -> Params:
        """The Table 1 parameters of ``"master"`` or ``"slave"``.

        Raises
        ------
        ModelError
            The side is a device of another kind (it has no Table 1 parameters).
        """
        dev = self.device(side)
        if not isinstance(dev, Table1Device):
            raise ModelError(f"the {side} is a {dev.kind} device: it has no Table 1 parameters",
                             key=side)
        return dev.params

    def gain_unit(self, name: str) -> str:
        """The unit of gain ``name`` (``"V/m"`` for ``master.Kp`` of a Table 1 master); ``Kp``
        alone (both sides tied) takes the master's."""
        side = name.partition(".")[0] if "." in name else "master"
        return _gain_unit(self.device(side), name)

    def with_parameters(self, side: str, values: Mapping[str, float]) -> Teleoperator:
        """The teleoperator with parameters of one side's device changed (Table 1 names, or
        ``Ke``, ``B6``, ``M6`` of a state-space device's contact load).

        Raises
        ------
        ParameterError
            An unknown name or a value outside its range (``key`` names it).
        """
        dev = self.device(side).with_parameters(values)
        return replace(self, **{side: _stored(getattr(self, side), dev)})

    def with_port_load(self, side: str, stiffness: float, damping: float) -> Teleoperator:
        """The teleoperator with a spring (N/m) and damper (N·s/m) to ground added at one
        side's interaction port (the operator's hand on the master)."""
        dev = self.device(side).with_port_load(stiffness, damping)
        return replace(self, **{side: _stored(getattr(self, side), dev)})

    def with_channels(
        self,
        channel: Channel | None = None,
        *,
        to_slave: Channel | None = None,
        to_master: Channel | None = None,
    ) -> Teleoperator:
        """The teleoperator with ``channel`` both ways, or with the channel of one direction
        (``to_slave``, ``to_master``) replaced; the effectors as they are.

        Raises
        ------
        ModelError
            A channel that is not a :class:`Channel`, or both ``channel`` and a direction.
        """
        if channel is not None and (to_slave is not None or to_master is not None):
            raise ModelError("give one channel for both directions, or one per direction",
                             key="channel")
        if channel is not None:
            to_slave = to_master = channel
        return replace(self, to_slave=to_slave or self.to_slave,
                       to_master=to_master or self.to_master)

    def with_delay(self, T: float) -> Teleoperator:
        """Both channels at delay (or time constant) ``T``, s: a ``none`` or ``delay`` channel
        becomes the pure delay ``Channel("delay", T)``; a ``lag`` or ``pade`` channel keeps its
        model and order with ``T`` as its time constant. Any ``extra_delay`` is dropped.

        Raises
        ------
        ModelError
            A ``T`` that is not a non-negative number of seconds (``key="channel.T"``).
        """
        def at(ch: Channel) -> Channel:
            if ch.model in ("none", "delay"):
                return Channel("delay", float(T))
            return replace(ch, T=float(T), extra_delay=0.0)

        return replace(self, to_slave=at(self.to_slave), to_master=at(self.to_master))

    def in_contact(self, Ke: float, B6: float | None = None, M6: float | None = None) -> Teleoperator:
        """The teleoperator with the slave's interaction port in contact with an environment
        of stiffness ``Ke`` (N/m) and, if given, damping ``B6`` (N·s/m) and mass ``M6`` (kg);
        every other parameter as it is.

        Raises
        ------
        ParameterError
            A value outside its range (``key`` names it).
        """
        dev = self.device("slave").in_contact(Ke, B6, M6)
        return replace(self, slave=_stored(self.slave, dev))

    def loop_plant(self, *, delay_terms: Sequence[str] = ()) -> LoopPlant:
        """The open loop (both effectors and both channels) with its controller structure.

        Parameters
        ----------
        delay_terms
            Channels (of :data:`CHANNELS`) whose output enters as a delayed term of its own at
            the channel's delay, zero included, sharing a term only with each other (after
            the other terms): how :func:`~teleop_design.analysis.delay.delay_margin` adds an
            extra delay to them. By default a channel with a delay enters as a delayed
            term, one term per distinct delay.

        Raises
        ------
        RequestError
            ``delay_terms`` names something other than a channel.
        """
        _check_delay_terms(delay_terms)
        Dm, Ds = self.device("master"), self.device("slave")
        Pm, Ps = Dm.plant(), Ds.plant()
        cm = self.to_slave.realization()  # master -> slave
        cs = self.to_master.realization()  # slave -> master
        nm, ns, ncm, ncs = Pm.n_states, Ps.n_states, cm.A.shape[0], cs.A.shape[0]
        n = nm + ns + ncm + ncs
        sl_m, sl_s = slice(0, nm), slice(nm, nm + ns)
        sl_cm, sl_cs = slice(nm + ns, nm + ns + ncm), slice(nm + ns + ncm, n)

        def row(P: Block, sl: slice, name: str) -> tuple[np.ndarray, np.ndarray]:
            return _row(P, sl, name, n)

        A = np.zeros((n, n))
        A[sl_m, sl_m], A[sl_s, sl_s] = Pm.A, Ps.A
        A[sl_cm, sl_cm], A[sl_cs, sl_cs] = cm.A, cs.A
        x3m, d = row(Pm, sl_m, "x3")
        x3s, d2 = row(Ps, sl_s, "x3")
        if np.any(d) or np.any(d2):
            raise ModelError(
                "the measured position feeds through from an input: the channel needs it to "
                "be a function of the state", key="ports.position")
        A[sl_cm] += cm.B @ (Dm.Sp * x3m)[None, :]
        A[sl_cs] += cs.B @ (Ds.Sp * x3s)[None, :]
        Bu = np.zeros((n, 2))
        Bw = np.zeros((n, 2))
        Bu[sl_m, 0], Bw[sl_m, 0] = Pm.B[:, 0], Pm.B[:, 1]
        Bu[sl_s, 1], Bw[sl_s, 1] = Ps.B[:, 0], Ps.B[:, 1]
        sides = (
            (0, Pm, sl_m, Ps, sl_s, cs, sl_cs, "to_master", Ds.Sp),
            (1, Ps, sl_s, Pm, sl_m, cm, sl_cm, "to_slave", Dm.Sp),
        )
        Cy, Dyu, Dyw, Cy_delayed = self._measurements(sides, n, delay_terms)

        z_rows = [
            row(Pm, sl_m, "x5"), row(Pm, sl_m, "v5"),
            row(Ps, sl_s, "x5"), row(Ps, sl_s, "v5"),
            row(Pm, sl_m, "x3"), row(Ps, sl_s, "x3"),
            row(Pm, sl_m, "F"), row(Ps, sl_s, "F"),
        ]
        side_of = (0, 0, 1, 1, 0, 1, 0, 1)
        Cz = np.array([c for c, _ in z_rows])
        Dzu = np.zeros((8, 2))
        Dzw = np.zeros((8, 2))
        for i, ((_, dd), k) in enumerate(zip(z_rows, side_of)):
            Dzu[i, k], Dzw[i, k] = dd[0], dd[1]

        states = (
            tuple(s.renamed("master") for s in Pm.states)
            + tuple(s.renamed("slave") for s in Ps.states)
            + tuple(Signal(f"to_slave.z{i + 1}", "m") for i in range(ncm))
            + tuple(Signal(f"to_master.z{i + 1}", "m") for i in range(ncs))
        )
        return LoopPlant(
            A=A, Bu=Bu, Bw=Bw, Cy=Cy, Dyu=Dyu, Dyw=Dyw, Cz=Cz, Dzu=Dzu, Dzw=Dzw,
            Cy_delayed=Cy_delayed,
            structure=_structure(Dm, Ds),
            states=states,
            controls=(Signal("master.u", Dm.command_unit), Signal("slave.u", Ds.command_unit)),
            inputs=(Signal("F_h", "N"), Signal("F_e", "N")),
            outputs=_TELEOP_OUTPUTS,
            velocity_rows={1: 0, 3: 2, 6: 5, 8: 7},  # per side: v_d from x_d, v3 from x3
            measurements=tuple(f"{side}.{m}" for side in ("master", "slave")
                               for m in ("x_d", "v_d", "x3", "v3", "F")),
        )

    def _measurements(
        self, sides: tuple, n: int, delay_terms: Sequence[str]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[DelayedTerm, ...]]:
        """``Cy``, ``Dyu``, ``Dyw`` and the delayed ``Cy_τ``: per side ``[xd, vd, x3, v3, F]``
        (D columns ``(u_m, u_s)`` and ``(F_h, F_e)``), the desired position and velocity from
        the other side through the channel, delayed where the channel is."""
        Cy = np.zeros((10, n))
        Dyu = np.zeros((10, 2))
        Dyw = np.zeros((10, 2))
        delayed: dict[tuple[bool, float], tuple[np.ndarray, list[str]]] = {}
        for k, P, sl, Po, slo, ch, slc, direction, Sp_o in sides:
            chan = getattr(self, direction)
            own = direction in delay_terms
            r = 5 * k
            xo, _ = _row(Po, slo, "x3", n)
            vo, dvo = _row(Po, slo, "v3", n)
            for j, name in enumerate(("x3", "v3", "F")):
                c, dd = _row(P, sl, name, n)
                Cy[r + 2 + j] = c
                Dyu[r + 2 + j, k] = dd[0]
                Dyw[r + 2 + j, k] = dd[1]
            xd = np.zeros(n)
            vd = np.zeros(n)
            xd[slc] = ch.C[0]
            vd[slc] = (ch.C @ ch.A)[0]
            xd += ch.D * Sp_o * xo
            vd += (ch.C @ ch.B)[0, 0] * Sp_o * xo if ch.A.size else 0.0
            vd += ch.D * Sp_o * vo
            dvd_u = ch.D * Sp_o * dvo[0]
            dvd_w = ch.D * Sp_o * dvo[1]
            if chan.delay > 0 or own:
                if dvd_u or dvd_w:
                    raise ModelError(
                        "an exact delay needs the measured velocity to be a function of the "
                        "state (for Table 1, a positive drive mass Jm·G² + M3)"
                    )
                Md, names = delayed.setdefault((own, chan.delay), (np.zeros((10, n)), []))
                Md[r], Md[r + 1] = xd, vd
                names.append(direction)
            else:
                Cy[r], Cy[r + 1] = xd, vd
                Dyu[r + 1, 1 - k] = dvd_u
                Dyw[r + 1, 1 - k] = dvd_w
        terms = tuple(
            DelayedTerm(tau, Md, tuple(c for c in CHANNELS if c in names))
            for (_, tau), (Md, names) in sorted(delayed.items(), key=lambda kv: kv[0])
        )
        return Cy, Dyu, Dyw, terms

    @property
    def digital(self) -> bool:
        """Whether a digital controller runs the law."""
        return self.controller is not None

    def with_controller(self, controller: DigitalController | None) -> Teleoperator:
        """The teleoperator with its law run by ``controller`` (``None``: continuous)."""
        return replace(self, controller=controller)

    def sampled_loop(self, gains: Mapping[str, float] | None = None) -> SampledLoop:
        """The sampled-data loop under the digital controller (:mod:`~teleop_design.models.digital`).

        Raises
        ------
        RequestError
            The teleoperator has no digital controller (``key="controller"``), or a bad gain.
        """
        _check_sensors({s: self.device(s) for s in ("master", "slave")}, gains or {})
        return sample_loop(self.loop_plant(), _needs_controller(self.controller), gains or {})

    def closed_loop(
        self, gains: Mapping[str, float] | None = None, *, delay_terms: Sequence[str] = ()
    ) -> ClosedLoop:
        """Close the loop with the given gains (missing ones are 0); ``delay_terms`` as
        :meth:`loop_plant`.

        Raises
        ------
        RequestError
            A nonzero ``Kf`` on a side without a force sensor (``key`` names it), or a bad
            gain.
        """
        _check_sensors({s: self.device(s) for s in ("master", "slave")}, gains or {})
        return close_loop(self.loop_plant(delay_terms=delay_terms), gains or {})


System = Effector | Teleoperator
"""Either system."""

_TELEOP_OUTPUTS = (
    Signal("x_h", "m"), Signal("v_h", "m/s"),
    Signal("x_e", "m"), Signal("v_e", "m/s"),
    Signal("master.x3", "m"), Signal("slave.x3", "m"),
    Signal("master.F", "N"), Signal("slave.F", "N"),
)


def _check_controller(controller: object) -> None:
    if controller is not None and not isinstance(controller, DigitalController):
        raise ModelError(
            f"controller must be a DigitalController or None, got {type(controller).__name__}",
            key="controller")


def _needs_controller(controller: DigitalController | None) -> DigitalController:
    if controller is None:
        raise RequestError(
            "this system has no digital controller (with_controller(DigitalController(Ts=...)))",
            key="controller")
    return controller


def _row(P: Block, sl: slice, name: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Output ``name`` of the device's port block ``P`` placed at ``sl`` of ``n`` states, and its
    D row (columns ``u``, ``F_ext``)."""
    c = np.zeros(n)
    c[sl] = P.C[_ROW[name]]
    return c, P.D[_ROW[name]]


def _check_delay_terms(delay_terms: Sequence[str]) -> None:
    if isinstance(delay_terms, str) or any(c not in CHANNELS for c in delay_terms):
        raise RequestError(
            f"delay_terms must be channel names ({', '.join(CHANNELS)}), got {delay_terms!r}",
            key="delay_terms",
        )


def _structure(master: Device, slave: Device) -> dict[str, np.ndarray]:
    """Gain name -> ``K_i`` (2 controls × 10 measurements) of the teleoperator's control law."""
    structure: dict[str, np.ndarray] = {}
    for k, side, p in ((0, "master", master), (1, "slave", slave)):
        r = 5 * k
        for gain, cols in (
            ("Kp", {r: 1.0, r + 2: -p.Sp}),
            ("Kf", {r + 4: -p.Sf}),
            ("Kd", {r + 1: 1.0, r + 3: -p.Sp}),
        ):
            K = np.zeros((2, 10))
            for col, v in cols.items():
                K[k, col] = v
            structure[f"{side}.{gain}"] = K
    return structure


def as_loop(system: System | ClosedLoop, gains: Mapping[str, float] | None = None) -> ClosedLoop:
    """The one way an analysis takes its input: ``system`` an
    :class:`~teleop_design.models.Effector` or :class:`~teleop_design.models.Teleoperator`
    closed with ``gains`` (missing gains are 0), or a :class:`ClosedLoop` with ``gains``
    changed (the others keep their nominal values).

    Raises
    ------
    RequestError
        ``system`` is neither (``key="system"``), has a digital controller (an analysis that
        takes one dispatches to :mod:`teleop_design.analysis.sampled` before this; ``key=
        "controller"``), or an unknown or bad gain (``key`` names it).
    """
    if isinstance(system, ClosedLoop):
        return system.with_gains(gains) if gains else system
    if not isinstance(system, (Effector, Teleoperator)):
        raise RequestError(
            f"system must be an Effector, a Teleoperator or a closed loop "
            f"(system.closed_loop(gains)), got "
            f"{type(system).__name__}",
            key="system",
        )
    if gains is not None and not isinstance(gains, Mapping):
        raise RequestError(
            f"gains must be a mapping of gain names to values, got {type(gains).__name__}",
            key="gains",
        )
    if system.controller is not None:
        raise RequestError(
            "this analysis takes a continuous controller; the system's digital controller "
            "has no continuous closed loop (system.with_controller(None) for the continuous "
            "counterpart)", key="controller")
    return system.closed_loop(gains)


def gain_unit(system: System | ClosedLoop, name: str) -> str:
    """The unit of gain ``name`` (``"master.Kp"``, ``"Kp"``): its side's command unit per m,
    N or m/s (``"V/m"`` for a Table 1 side, ``"A/m"`` for a current-commanded device), for a
    system or a closed loop (which keeps its controls' units). A name that is not a gain has
    no unit (``""``)."""
    if isinstance(system, ClosedLoop):
        return system.gain_unit(name)
    try:
        return system.gain_unit(name)
    except RequestError:
        return ""
