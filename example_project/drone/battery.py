"""Battery monitor: state of charge, voltage and temperature of the 4S LiPo pack.

Electrical power is estimated from the rotor thrust the airframe actually
produces, by momentum theory: the ideal induced power of a rotor system of
total disc area A lifting T is ``P = T^1.5 / sqrt(2 rho A)``; the motors,
ESCs and propellers deliver it at a figure of merit (``FIGURE_OF_MERIT``,
about 0.6 for small rotors), and the avionics draw a constant
``AVIONICS_POWER`` on top. The pack stores ``capacity_mah / 1000 * 3600 *
NOMINAL_VOLTAGE`` joules; the state of charge is the fraction left (energy
counting, as PX4's SITL battery drains linearly in energy).

The terminal voltage follows a LiPo resting-voltage curve, less the drop
across the pack's internal resistance: ``V = V_rest(SoC) - I R`` with
``I = P / V_rest`` (ArduPilot's SITL battery works the same way).

Temperature (``thermal.py``): the pack's I^2 R heat and the airflow over its
tray (``airspeed``) drive the pack's thermal network, at the ambient
``ambient_temp``; its mean cell temperature T sets the internal resistance,
``R(T)`` (Arrhenius), and the usable capacity, ``kappa(T)`` of the rated one.
The ``battery`` signal is the autopilot's state of charge: the fraction of
the charge it can still draw, counted against the capacity usable at the
pack's temperature, so the chemical energy drawn (the load's ``P`` plus the
loss ``I^2 R(T)`` inside the pack) drains it at
``SoC' = -(P + I^2 R(T)) / (E_rated kappa(T))``. A cold pack drains faster on
both counts and reaches critical sooner; a pack that warms up drains slower
from then on, without a jump in the reading (the coulomb counting with a
temperature-dependent capacity of equivalent-circuit battery models). The
network is advanced every ``THERMAL_RATE`` period with the mean heat and
airspeed of that period; in between, T, R(T), kappa(T) and the rest voltage
in ``I = P / V_rest`` are held. At reset the pack is at the thermal steady
state of the hover over home (hover power, the wind as airspeed): a scenario
starts late in a flight, after many minutes at about that load.

``battery_warning`` is 1 below ``battery_low``: a warning only (as PX4's
BAT_LOW_THR), for the ground station. Acting on critical battery is the
emergency controller's job.

The full model runs ``BatteryMonitor`` with the whole network
(``thermal.FullPack``); the surrogate runs ``CondensedBattery``, the same
code over the condensed network (``thermal.CondensedPack``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pytest_cpsprop.skipping import Flowing, Forecast

from . import constants as K
from .thermal import PackModel, capacity_factor, condensed_pack, full_pack, resistance_factor


def electrical_power(thrust: float) -> float:
    """Electrical power (W) drawn to produce ``thrust`` (N) in hover-like flight."""
    t = thrust if thrust > 0.0 else 0.0
    return t * _sqrt(t) * _INDUCED / K.FIGURE_OF_MERIT + K.AVIONICS_POWER


_INDUCED = 1.0 / math.sqrt(2.0 * K.RHO * K.TOTAL_DISC_AREA)
_sqrt = math.sqrt


def pack_energy(capacity_mah: float) -> float:
    """Stored energy (J) of a pack of ``capacity_mah`` at the nominal voltage."""
    return capacity_mah / 1000.0 * 3600.0 * K.NOMINAL_VOLTAGE


def _curve_segments() -> tuple[tuple[float, float, float, float, float, float], ...]:
    """The resting-voltage curve as segments (lo, hi, s0, v0, dv, ds).

    On lo < soc <= hi the cell voltage is ``v0 + dv * (soc - s0) / ds``; the
    two ends, below the first point and above the last, are constant (dv = 0).
    """
    curve = K.CELL_VOLTAGE_CURVE
    inf = math.inf
    segments = [(-inf, curve[0][0], 0.0, curve[0][1], 0.0, 1.0)]
    for (s0, v0), (s1, v1) in itertools.pairwise(curve):
        segments.append((s0, s1, s0, v0, v1 - v0, s1 - s0))
    segments.append((curve[-1][0], inf, 0.0, curve[-1][1], 0.0, 1.0))
    return tuple(segments)


_SEGMENTS = _curve_segments()


def _segment(soc: float) -> tuple[float, float, float, float, float, float]:
    for seg in _SEGMENTS:
        if soc <= seg[1]:
            return seg
    return _SEGMENTS[-1]


def resting_voltage(soc: float) -> float:
    """Pack resting voltage at state of charge ``soc`` (piecewise linear)."""
    _, _, s0, v0, dv, ds = _segment(soc)
    return (v0 + dv * (soc - s0) / ds) * K.CELLS


class BatteryMonitor(Flowing):
    """Energy counting from thrust, a thermal network for the pack temperature.

    Within a thermal period the loss and drain rates are held, so the charge
    drawn since the period began is ``drain (sum P + loss sum P^2)``: a step
    adds its power and its square to two sums that do not depend on the
    rates, and the charge is the period's start less that (which is what
    lets ``forecast`` take every period's sums in one pass). The charge only
    moves by a small amount per step, so the segment of the voltage curve
    it is on is kept from one step to the next and looked up again only when
    the charge leaves it.
    """

    name = "battery"
    reads = ("thrust", "airspeed")
    writes = ("battery", "battery_voltage", "battery_warning", "pack_temp")
    params = ("battery0", "capacity_mah", "battery_low", "ambient_temp", "wind_speed")
    rate = K.CONTROL_RATE

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)
        #: control periods per thermal step
        self.stride = round(self.rate / K.THERMAL_RATE)
        self.state = ("soc", *(f"pack_node_{k}" for k in range(self.pack.dimension)))

    @staticmethod
    def thermal() -> PackModel:
        """The pack's thermal model: the whole network."""
        return full_pack()

    @property
    def pack(self) -> PackModel:
        """The thermal model, built once per process and shared: it holds only
        offline data (the run's temperatures are ``nodes``), so a run's
        restore need not deep-copy it."""
        return self.thermal()

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.soc = float(config["battery0"])
        self.low = float(config["battery_low"])
        self.ambient = float(config["ambient_temp"])
        self._energy = pack_energy(float(config["capacity_mah"]))
        self._seg = _segment(self.soc)
        hover = electrical_power(K.MASS * K.GRAVITY)
        self.nodes, q = self._steady(hover, float(config["wind_speed"]))
        self._hold(q, float(config["wind_speed"]))
        self._begin()
        return self._publish(K.AVIONICS_POWER)

    def _begin(self) -> None:
        """A thermal period starts: its sums are empty, its charge is the current."""
        self._start = self.soc
        self._power = self._squared = self._air = 0.0
        self.phase = 0

    def _steady(self, power: float, airspeed: float) -> tuple[np.ndarray, float]:
        """The pack's steady state at ``power``.

        The heat q depends on R(T), so this is a fixed point; but for a given
        airspeed the network is linear in q, ``T = T_0 + q T_1``, so two
        solves give every candidate and the iteration is on one number (it
        contracts: R changes slowly with T).
        """
        pack, ambient = self.pack, self.ambient
        cold = pack.steady(0.0, airspeed, ambient)
        per_watt = pack.steady(1.0, airspeed, ambient) - cold
        t0 = pack.cell_temperature(cold, 0.0, airspeed, ambient)
        t1 = pack.cell_temperature(per_watt, 1.0, airspeed, 0.0)
        current = power / resting_voltage(self.soc)
        q = 0.0
        for _ in range(100):
            new = current * current * K.PACK_RESISTANCE * resistance_factor(t0 + q * t1)
            if abs(new - q) < 1e-13:
                break
            q = new
        return cold + q * per_watt, q

    def _hold(self, q: float, airspeed: float) -> None:
        """What the next thermal period holds: T, R(T), the drain and loss rates."""
        temp = self.pack.cell_temperature(self.nodes, q, airspeed, self.ambient)
        self.temp = temp
        self.resistance = K.PACK_RESISTANCE * resistance_factor(temp)
        rest = resting_voltage(self.soc if self.soc > 0.0 else 0.0)
        self._loss = self.resistance / (rest * rest)          # I^2 R = loss * P^2
        self._drain = 1.0 / (self.rate * self._energy * capacity_factor(temp))

    def _advance(self, squared: float, air: float) -> None:
        """The period's end: the network stepped with its mean heat
        (``loss sum P^2`` over it) and airspeed."""
        q, u = squared * self._loss / self.stride, air / self.stride
        self.nodes = self.pack.advance(self.nodes, q, u, self.ambient)
        self._hold(q, u)

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float]:
        power = electrical_power(bus["thrust"])
        self._power += power
        self._squared += power * power
        soc = self._start - (self._power + self._squared * self._loss) * self._drain
        self.soc = soc if soc > 0.0 else 0.0
        self._air += bus["airspeed"]
        self.phase += 1
        if self.phase == self.stride:
            self._advance(self._squared, self._air)
            self._begin()
        return self._publish(power)

    def forecast(self, t: Any, inputs: Mapping[str, Any]) -> Forecast:
        """The next steps at once: the same operations as ``step``, on arrays.

        The sums of a period (power, squared power, airspeed) do not depend
        on the rates, so all periods' running sums are one
        ``np.add.accumulate`` along the rows of a table with a row per period
        and a column per step (``cumsum`` adds left to right, as the steps
        do; the empty places add zeros, which change nothing). The periods
        are then advanced one by one, a network step each, with numbers
        only, and the charge of every step comes from its period's start and
        rates, on the same table. The forecast is the stepped run to the
        last bit.
        """
        thrust = np.asarray(inputs["thrust"], dtype=float)
        air = np.asarray(inputs["airspeed"], dtype=float)
        n, stride, phase = len(thrust), self.stride, self.phase
        lift = np.where(thrust > 0.0, thrust, 0.0)
        power = lift * np.sqrt(lift) * _INDUCED / K.FIGURE_OF_MERIT + K.AVIONICS_POWER
        # step i at place phase + i of the table read row by row: the current
        # period is row 0, and what it summed before this stretch sits in the
        # place before its first step (zeros before that)
        periods = max(1, -(-(phase + n) // stride))
        table = np.zeros((periods, stride, 3))
        flat = table.reshape(-1, 3)
        if phase:
            flat[phase - 1] = self._power, self._squared, self._air
        steps = flat[phase:phase + n]
        steps[:, 0] = power
        np.multiply(power, power, out=steps[:, 1])
        steps[:, 2] = air
        _accumulate(table, axis=1, out=table)
        saved = (self.soc, self.nodes, self.temp, self.resistance, self._loss, self._drain)
        #: each period's (start, loss, drain), then its end's (nodes, temp, resistance)
        rates = [(self._start, self._loss, self._drain)]
        ends = [(self.nodes, self.temp, self.resistance)]
        complete = (phase + n) // stride
        try:
            for drawn, squared, airflow in table[:complete, -1].tolist():
                start, loss, drain = rates[-1]
                soc = start - (drawn + squared * loss) * drain
                self.soc = soc if soc > 0.0 else 0.0
                self._advance(squared, airflow)
                rates.append((self.soc, self._loss, self._drain))
                ends.append((self.nodes, self.temp, self.resistance))
        finally:
            (self.soc, self.nodes, self.temp, self.resistance, self._loss, self._drain) = saved
        start, loss, drain = (np.array(c)[:periods, None] for c in zip(*rates, strict=True))
        charge = start - (table[:, :, 0] + table[:, :, 1] * loss) * drain
        soc_out = np.maximum(charge.reshape(-1)[phase:phase + n], 0.0)
        # a period's steps publish its temperature, the one that ends it the next
        temps = np.empty((2, periods, stride))   # temperature, resistance
        for row, column in enumerate(([e[1] for e in ends], [e[2] for e in ends])):
            temps[row] = np.array(column)[:periods, None]
            temps[row, :complete, -1] = column[1:]
        temp_out, resistance_out = temps.reshape(2, -1)[:, phase:phase + n]
        _, his, s0, v0, dv, ds = _SEGMENT_TABLE
        i = np.searchsorted(his, soc_out, side="left")
        rest = (v0[i] + dv[i] * (soc_out - s0[i]) / ds[i]) * _CELLS
        outputs = {"battery": soc_out,
                   "battery_voltage": rest - power / rest * resistance_out,
                   "battery_warning": np.where(soc_out < self.low, 1.0, 0.0),
                   "pack_temp": temp_out}

        def commit(m: int) -> None:
            k, place = divmod(phase + m, stride)     # m steps end in period k
            self.soc = float(soc_out[m - 1])
            self._seg = _segment(self.soc)
            self.nodes, self.temp, self.resistance = ends[k]
            self._start, self._loss, self._drain = rates[k]
            if place:
                self._power, self._squared, self._air = flat[phase + m - 1].tolist()
            else:
                self._power = self._squared = self._air = 0.0
            self.phase = place

        return Forecast(outputs, commit)

    def _publish(self, power: float) -> dict[str, float]:
        soc = self.soc
        seg = self._seg
        if not seg[0] < soc <= seg[1]:
            self._seg = seg = _segment(soc)
        _, _, s0, v0, dv, ds = seg
        rest = (v0 + dv * (soc - s0) / ds) * _CELLS
        out = self._out
        out["battery"] = soc
        out["battery_voltage"] = rest - power / rest * self.resistance
        out["battery_warning"] = 1.0 if soc < self.low else 0.0
        out["pack_temp"] = self.temp
        return out


class CondensedBattery(BatteryMonitor):
    """The battery monitor over the condensed thermal network (the surrogate's)."""

    name = "condensed_battery"

    @staticmethod
    def thermal() -> PackModel:
        return condensed_pack()


_CELLS = K.CELLS
_accumulate = np.add.accumulate


#: the curve segments as columns (lo, hi, s0, v0, dv, ds), for ``forecast``
_SEGMENT_TABLE = tuple(np.array(column) for column in zip(*_SEGMENTS, strict=True))
