"""The battery pack's thermal network and its condensed stand-in (issue 17, item 4).

The surrogate's battery (``CondensedBattery``) runs the pack network
condensed with ``AffineCondensation``; the full model's (``BatteryMonitor``)
solves the whole network. Static condensation is exact in steady state; in a
transient the eliminated nodes follow the kept ones quasi-statically
(Guyan), which is the error this file bounds:

* ``BOUND_TEMP``: the mean cell temperature of the condensed battery stays
  within 0.25 K of the full one, on flights of the example (the surrogate's
  thrust and airspeed, one per ambient temperature) and on a harsh synthetic
  profile (heat stepping between 2 and 6 W every 20 s, airflow between 3 and
  12 m/s every 10 s); the error is the lag of the heat's own in-plane rise
  (0.031 K per W, recovered at once by the condensed model), so it scales
  with how fast the heat changes;
* ``BOUND_SOC``: the state of charge within 2e-5, and the first sample of
  critical battery the same or one sample apart.

``python tests/test_thermal.py`` prints the measured figures (when this was
written: 0.106 K, 4.9e-6 and no sample apart on the flights, 0.125 K on the
steps; the wrong condensation 0.99 K, 4.6e-5, 24 samples and 2.76 K).

A condensation that keeps only the kept nodes' own heat capacity (the
eliminated cell columns' capacity lost, instead of condensed as G^T C G)
is the wrong one that ``test_the_bound_fails_a_wrong_condensation`` shows
the bound catches.
"""

from __future__ import annotations

import random
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "example_project"))

from drone import constants as K
from drone.battery import BatteryMonitor, CondensedBattery
from drone.model import build_system
from drone.thermal import (
    CondensedPack,
    FullPack,
    build_network,
    capacity_factor,
    condensed_pack,
    full_pack,
    resistance_factor,
)
from pytest_cpsprop import simulate

PHI = ("always((battery < battery_critical and altitude > 1.0) "
       "implies eventually[0:2](deployed > 0.5))")
BOUND_TEMP = 0.25    # K
BOUND_SOC = 2e-5
AMBIENTS = (-20.0, 0.0, 15.0, 40.0)


class WrongPack(CondensedPack):
    """The condensation with the kept nodes' own capacity only: the eliminated
    cell columns' heat capacity is lost instead of condensed."""

    def __init__(self) -> None:
        super().__init__()
        self.capacity = np.diag(self.network.capacity[list(self.keep)])
        self._c_dt = self.capacity / self.dt
        self._pencils(self.network)     # the step's operator from the wrong capacity


_WRONG: list[WrongPack] = []


class WronglyCondensedBattery(BatteryMonitor):
    name = "wrong_battery"

    @staticmethod
    def thermal() -> Any:
        if not _WRONG:
            _WRONG.append(WrongPack())
        return _WRONG[0]


def example_flights() -> list[tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray]]:
    """Four flights of the patched example (so some go critical and fly on),
    one per ambient temperature: the surrogate's thrust and airspeed, and the
    full network's battery on them (the reference)."""
    system = build_system(patched=True)
    rng = random.Random(11)
    out = []
    for ambient in AMBIENTS:
        config = system.space.complete(system.space.sample(rng))
        config["ambient_temp"] = ambient
        trace = simulate(system, config, fidelity="surrogate", property=PHI)
        thrust, airspeed = trace.signals["thrust"], trace.signals["airspeed"]
        out.append((config, thrust, airspeed, fly(BatteryMonitor, config, thrust, airspeed)))
    return out


@pytest.fixture(scope="module")
def flights() -> list[tuple[dict[str, Any], np.ndarray, np.ndarray, np.ndarray]]:
    return example_flights()


@pytest.fixture(scope="module")
def full_steps() -> np.ndarray:
    return step_profile(full_pack(), -20.0)


def fly(battery_class: type[BatteryMonitor], config: dict[str, Any], thrust: np.ndarray,
        airspeed: np.ndarray) -> np.ndarray:
    """The battery's (soc, pack_temp) on given inputs, one row per control period."""
    battery = battery_class()
    battery.reset(config)
    rows = []
    for i, (f, u) in enumerate(zip(thrust.tolist(), airspeed.tolist(), strict=True)):
        out = battery.step(i / battery.rate, {"thrust": f, "airspeed": u})
        rows.append((out["battery"], out["pack_temp"]))
    return np.array(rows)


def errors(candidate: type[BatteryMonitor], flights: list) -> dict[str, float]:
    """Largest differences of ``candidate`` from the full network's battery."""
    worst = {"temp": 0.0, "soc": 0.0, "critical_samples": 0.0}
    for config, thrust, airspeed, ref in flights:
        got = fly(candidate, config, thrust, airspeed)
        worst["soc"] = max(worst["soc"], float(np.abs(got[:, 0] - ref[:, 0]).max()))
        worst["temp"] = max(worst["temp"], float(np.abs(got[:, 1] - ref[:, 1]).max()))
        first = [np.flatnonzero(x[:, 0] < config["battery_critical"]) for x in (ref, got)]
        if len(first[0]) != len(first[1]) and not (len(first[0]) and len(first[1])):
            worst["critical_samples"] = np.inf
        elif len(first[0]):
            worst["critical_samples"] = max(worst["critical_samples"],
                                            float(abs(first[0][0] - first[1][0])))
    return worst


def within_bound(worst: dict[str, float]) -> bool:
    return (worst["temp"] <= BOUND_TEMP and worst["soc"] <= BOUND_SOC
            and worst["critical_samples"] <= 1)


def step_profile(pack: FullPack | CondensedPack, ambient: float) -> np.ndarray:
    """Mean cell temperature under heat steps (2/6 W, 20 s) and airflow steps
    (3/12 m/s, 10 s) for 2 minutes, from the steady state."""
    state = pack.steady(2.0, 3.0, ambient)
    out = []
    for k in range(int(120 * K.THERMAL_RATE)):
        t = (k + 1) / K.THERMAL_RATE
        q = 6.0 if (t // 20) % 2 else 2.0
        u = 12.0 if (t // 10) % 2 else 3.0
        state = pack.advance(state, q, u, ambient)
        out.append(pack.cell_temperature(state, q, u, ambient))
    return np.array(out)


# -- the condensation ----------------------------------------------------------------
def test_the_condensation_takes_the_exact_path_and_shrinks_the_state():
    full, reduced = full_pack(), condensed_pack()
    assert full.dimension == 232 and reduced.dimension == 16
    assert reduced.affine.path == "exact"      # the airspeed touches only kept nodes
    assert reduced.affine.internal_terms == (0,)
    # the Guyan capacity is symmetric positive definite and keeps the pack's total
    C = reduced.capacity
    assert np.allclose(C, C.T)
    assert np.linalg.eigvalsh(C).min() > 0
    assert C.sum() == pytest.approx(full.network.capacity.sum(), rel=1e-9)


def test_the_full_network_is_solved_exactly_at_every_node():
    """The banded solver with the tray as border is a direct solve of all nodes."""
    from drone.thermal import convection_coefficient

    full = full_pack()
    net = full.network
    assert 0 < full.solver.width < 20 and len(full.solver.border) == 4
    A = net.operator(convection_coefficient(9.0))
    A[np.diag_indices_from(A)] += net.capacity / 2.0
    b = np.random.default_rng(3).standard_normal(net.n)
    x = full.solver.solve(A, b)
    assert np.abs(x - np.linalg.solve(A, b)).max() <= 1e-12 * np.abs(x).max()


@pytest.mark.parametrize("airspeed", [0.0, 5.0, 15.0])
@pytest.mark.parametrize("ambient", AMBIENTS)
def test_the_condensation_is_exact_in_steady_state(airspeed, ambient):
    full, reduced = full_pack(), condensed_pack()
    exact = full.steady(3.0, airspeed, ambient)
    kept = reduced.steady(3.0, airspeed, ambient)
    assert np.abs(exact[list(reduced.keep)] - kept).max() < 1e-9
    assert np.abs(reduced.expand(kept, 3.0, airspeed, ambient) - exact).max() < 1e-9
    assert reduced.cell_temperature(kept, 3.0, airspeed, ambient) == pytest.approx(
        full.cell_temperature(exact), abs=1e-9)


def test_the_online_stage_equals_a_condensation_from_scratch():
    """AffineCondensation.evaluate at an airspeed is condense(K(u), F(u))."""
    from drone.thermal import convection_coefficient
    from pytest_cpsprop.reduction import condense

    net, reduced = build_network(), condensed_pack()
    h = convection_coefficient(7.0)
    online = reduced.condensed(2.5, 7.0, -5.0)
    direct = condense(net.operator(h), net.load(2.5, h, -5.0), reduced.keep)
    assert np.allclose(online.K, direct.K, rtol=1e-10, atol=1e-12)
    assert np.allclose(online.F, direct.F, rtol=1e-10, atol=1e-12)


def test_the_condensed_step_is_the_solve_of_the_online_stage():
    """advance() and steady() go through pencils in h, no solve; they give the
    temperatures that a solve of the online stage's K~(u), F~(u) gives."""
    reduced = condensed_pack()
    state = reduced.steady(3.0, 2.0, 10.0)
    for q, u, ambient in ((0.0, 0.0, -20.0), (2.5, 7.0, -5.0), (8.0, 15.0, 40.0)):
        online = reduced.condensed(q, u, ambient)
        assert online.F is not None
        step = np.linalg.solve(reduced.capacity / reduced.dt + online.K,
                               reduced.capacity / reduced.dt @ state + online.F)
        assert np.allclose(reduced.advance(state, q, u, ambient), step, rtol=0, atol=1e-11)
        assert np.allclose(reduced.steady(q, u, ambient), online.solve_kept(),
                           rtol=0, atol=1e-11)


# -- the error bound -------------------------------------------------------------------
def test_the_condensed_battery_stays_within_the_bound_on_flights(flights):
    worst = errors(CondensedBattery, flights)
    assert within_bound(worst), worst


def test_the_condensed_network_stays_within_the_bound_under_steps(full_steps):
    gap = np.abs(full_steps - step_profile(condensed_pack(), -20.0))
    assert gap.max() <= BOUND_TEMP


def test_the_bound_fails_a_wrong_condensation(flights, full_steps):
    worst = errors(WronglyCondensedBattery, flights)
    assert not within_bound(worst), worst
    gap = np.abs(full_steps - step_profile(WronglyCondensedBattery.thermal(), -20.0))
    assert gap.max() > BOUND_TEMP


# -- what the temperature does --------------------------------------------------------------
def test_the_cited_points_of_resistance_and_capacity():
    assert resistance_factor(25.0) == pytest.approx(1.0)
    assert resistance_factor(-20.0) == pytest.approx(2.0)          # Castle Creations' halving
    assert capacity_factor(-20.0) == pytest.approx(0.60)
    assert capacity_factor(0.0) == pytest.approx(0.85)
    assert capacity_factor(25.0) == capacity_factor(40.0) == pytest.approx(1.0)
    assert capacity_factor(-30.0) == pytest.approx(0.60)


def first_critical(fidelities: tuple[str, ...]) -> dict[tuple[str, float], int]:
    """The first critical sample of one configuration at three ambients."""
    system = build_system(patched=False)
    base = system.space.complete({"battery0": 0.10, "battery_critical": 0.07,
                                  "capacity_mah": 3000.0, "cruise_alt": 30.0})
    first = {}
    for fidelity in fidelities:
        for ambient in (-20.0, 15.0, 40.0):
            trace = simulate(system, {**base, "ambient_temp": ambient}, fidelity=fidelity,
                             property=PHI)
            battery = trace.signals["battery"]
            below = np.flatnonzero(battery < base["battery_critical"])
            first[fidelity, ambient] = int(below[0]) if len(below) else len(battery)
            assert trace.signals["pack_temp"][0] > ambient    # the pack runs warmer than the air
    return first


def test_a_cold_pack_goes_critical_sooner_on_both_fidelities():
    first = first_critical(("surrogate", "full"))
    for fidelity in ("surrogate", "full"):
        assert first[fidelity, -20.0] < first[fidelity, 15.0] <= first[fidelity, 40.0]
    for ambient in (-20.0, 15.0, 40.0):   # the two fidelities within a second
        assert abs(first["surrogate", ambient] - first["full", ambient]) <= 48


def test_ambient_temp_is_searched_because_the_battery_reads_the_pack():
    cut = build_system(patched=False).slice(PHI)
    assert "ambient_temp" in cut.params
    assert "battery->condensed_battery" in cut.line()


def measured() -> dict[str, Any]:
    """The figures the bound is stated against (``python tests/test_thermal.py``)."""
    runs = example_flights()
    steps = step_profile(full_pack(), -20.0)
    net, reduced = full_pack().network, condensed_pack()
    light = [c for c, kind in zip(net.capacity, net.kinds, strict=True)
             if kind not in ("cell", "tray")]
    starts = {}
    system = build_system(patched=False)
    base = system.space.complete({"battery0": 0.10, "battery_critical": 0.07,
                                  "capacity_mah": 3000.0, "cruise_alt": 30.0})
    for ambient in (-20.0, 15.0, 40.0):
        trace = simulate(system, {**base, "ambient_temp": ambient}, fidelity="full",
                         property=PHI)
        starts[ambient] = round(float(trace.signals["pack_temp"][0]), 2)
    return {
        "heat capacity J/K (wrap, tape, foam, air; all)": (round(float(sum(light)), 2),
                                                          round(float(net.capacity.sum()), 2)),
        "mean cell rise per W of the load shape, K": round(reduced._mean_gen, 4),
        "pack temperature at the start of first_critical's runs, C": starts,
        "condensed flights": errors(CondensedBattery, runs),
        "wrong flights": errors(WronglyCondensedBattery, runs),
        "condensed steps K": float(np.abs(steps - step_profile(condensed_pack(), -20.0)).max()),
        "wrong steps K": float(np.abs(steps - step_profile(WronglyCondensedBattery.thermal(),
                                                           -20.0)).max()),
    }


if __name__ == "__main__":
    for key, value in measured().items():
        print(f"{key}: {value}")
