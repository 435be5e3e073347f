"""Battery monitor: state of charge and voltage of the 4S LiPo pack.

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

``battery_warning`` is 1 below ``battery_low``: a warning only (as PX4's
BAT_LOW_THR), for the ground station. Acting on critical battery is the
emergency controller's job.

This component runs unchanged in the full model and in the surrogate.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from pytest_cpsprop.skipping import Flowing, Forecast

from . import constants as K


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
    """Energy counting from thrust; SoC, terminal voltage and a low warning.

    The charge only moves by a small amount per step, so the segment of the
    voltage curve it is on is kept from one step to the next and looked up
    again only when the charge leaves it.
    """

    name = "battery"
    reads = ("thrust",)
    writes = ("battery", "battery_voltage", "battery_warning")
    params = ("battery0", "capacity_mah", "battery_low")
    rate = K.CONTROL_RATE
    state = ("soc",)

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.soc = float(config["battery0"])
        self.low = float(config["battery_low"])
        self._drain = 1.0 / (self.rate * pack_energy(float(config["capacity_mah"])))
        self._seg = _segment(self.soc)
        return self._publish(K.AVIONICS_POWER)

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float]:
        power = electrical_power(bus["thrust"])
        soc = self.soc - power * self._drain
        self.soc = soc = soc if soc > 0.0 else 0.0
        return self._publish(power)

    def forecast(self, t: Any, inputs: Mapping[str, Any]) -> Forecast:
        """The next steps at once: the same operations as ``step``, on arrays.

        The charge is a running sum (``cumsum`` adds left to right, as the
        steps do), so the forecast is the stepped run to the last bit.
        """
        thrust = np.asarray(inputs["thrust"], dtype=float)
        lift = np.where(thrust > 0.0, thrust, 0.0)
        power = lift * np.sqrt(lift) * _INDUCED / K.FIGURE_OF_MERIT + K.AVIONICS_POWER
        charge = np.empty(len(power) + 1)
        charge[0] = self.soc
        np.negative(power * self._drain, out=charge[1:])
        soc = np.cumsum(charge)[1:]
        soc = np.where(soc > 0.0, soc, 0.0)
        _, his, s0, v0, dv, ds = _SEGMENT_TABLE
        i = np.searchsorted(his, soc, side="left")
        rest = (v0[i] + dv[i] * (soc - s0[i]) / ds[i]) * _CELLS
        outputs = {"battery": soc, "battery_voltage": rest - power / rest * _RESISTANCE,
                   "battery_warning": np.where(soc < self.low, 1.0, 0.0)}

        def commit(m: int) -> None:
            self.soc = float(soc[m - 1])
            self._seg = _segment(self.soc)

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
        out["battery_voltage"] = rest - power / rest * _RESISTANCE
        out["battery_warning"] = 1.0 if soc < self.low else 0.0
        return out


_CELLS = K.CELLS
_RESISTANCE = K.PACK_RESISTANCE


#: the curve segments as columns (lo, hi, s0, v0, dv, ds), for ``forecast``
_SEGMENT_TABLE = tuple(np.array(column) for column in zip(*_SEGMENTS, strict=True))
