r"""Reduced stand-ins for the parachute property's surrogate.

Two components replace parts of the full model when a property needs only
``battery``, ``altitude``, the mode and the parachute signals:

``VerticalFlight`` (stands in for ``airframe``)
    The vertical closed loop -- altitude controller, attitude loop, mixer,
    rotors, rigid body -- reduced to the altitude and climb rate. Derived
    below from the full model's constants; nothing is tuned by hand.
``ReducedModes`` (stands in for ``mission``)
    The mode machine restricted to the modes a property run can visit,
    Q_phi = {GOTO, PARACHUTE}: it starts in GOTO at ``cruise_alt`` and
    switches to PARACHUTE on ``chute_cmd``.

Derivation of VerticalFlight
----------------------------
The full plant, around level hover, with the rotor thrust T and its command
T_c (the mixer preserves total thrust, row 1 of its allocation matrix)::

    z'   = v
    m v' = T cos(roll) cos(pitch) - m g - c_d v            (c_d = BODY_DRAG)
    T'   = (T_c - T) / tau_m                               (tau_m = MOTOR_TAU)

The last line is the motor lag w' = (w_c - w) / tau_m linearised through
T = KF w^2: T' = 2 KF w w' ~= (T_c - T) / tau_m. The attitude states enter
only through cos(roll) cos(pitch), whose derivative at level flight is zero,
so at first order the attitude loop is decoupled from the vertical channel
and residualising it leaves the channel unchanged. In deviations from hover
(dT = T - m g) the linear model is x = (z, v, dT)::

        [0    1       0   ]       [0      ]
    A = [0  -c_d/m   1/m  ]   B = [0      ]    u = T_c - m g
        [0    0   -1/tau_m]       [1/tau_m]

tau_m = 0.03 s (a closed-loop pole near -27 rad/s) against the altitude
loop's poles near -0.25 and -2.0 +/- 0.9j rad/s (``closed_loop_poles``,
mapped from the discrete poles by s = ln(z) / h): the thrust state is fast. Residualising it (singular perturbation: dT' = 0)
is the static condensation of the fast block, the same Schur complement as
K~ = Kpp - Kpi Kii^-1 Kip in the paper::

    A~ = A_ss - A_sf A_ff^-1 A_fs      B~ = B_s - A_sf A_ff^-1 B_f

which gives m v' = (T_c - m g) - c_d v. That continuous model is discretised
exactly for the zero-order hold of the 48 Hz flight software (matrix
exponential of [[A~, B~], [0, 0]] h, h = 1/48 s), and closed with the
position controller's own vertical law (``flight.VerticalChannel``: the
POS_KP_Z, VEL_KP_Z, VEL_KI_Z gains and the climb / sink / acceleration
limits) and thrust limits (``flight.vertical_thrust``: MIN_THRUST and
MAX_TOTAL_THRUST = 4 KF W_MAX^2, the mixer's). The thrust written for the
battery is T_c = m (g + a_z), clipped.

Under ``motor_cut`` the rotors give no thrust and the model is nonlinear
(canopy drag F = canopy * 0.5 rho Cd A |v| v, the airframe's model, on the
vertical velocity only)::

    m v' = -m g - c_d v - canopy * CANOPY_K |v| v

integrated at the physics rate (five sub-steps per control step, the
semi-implicit Euler that PyBullet uses). On touching the ground the model
stops, as the airframe does.

What the reduction leaves out, and so where the surrogate differs from the
full model: the extra thrust for horizontal flight (tilt against body drag
and during accelerations: a few percent of power in strong wind, which the
battery integrates), the altitude dips the lateral manoeuvres cause, the
motor spin-down after a cut, and the horizontal air speed that adds to the
canopy drag while the vehicle drifts up to wind speed. ``closed_loop_poles``
compares the closed loop with and without the thrust state.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from pytest_cpsprop.system import Component

from . import constants as K
from .constants import GOTO, PARACHUTE
from .flight import VerticalChannel, vertical_thrust

CONTROL_DT = 1.0 / K.CONTROL_RATE
PHYSICS_SUBSTEPS = int(round(K.PHYSICS_RATE / K.CONTROL_RATE))


# -- the linear algebra of the derivation --------------------------------------
def vertical_model() -> tuple[np.ndarray, np.ndarray]:
    """Linearised full vertical channel: x = (z, v, dT), u = T_c - m g."""
    m, cd, tau = K.MASS, K.BODY_DRAG, K.MOTOR_TAU
    a = np.array([[0.0, 1.0, 0.0],
                  [0.0, -cd / m, 1.0 / m],
                  [0.0, 0.0, -1.0 / tau]])
    b = np.array([[0.0], [0.0], [1.0 / tau]])
    return a, b


def residualize(a: np.ndarray, b: np.ndarray, fast: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Freeze the ``fast`` states at their quasi-steady value (x_f' = 0).

    A~ = A_ss - A_sf A_ff^-1 A_fs, B~ = B_s - A_sf A_ff^-1 B_f.
    """
    n = a.shape[0]
    slow = [i for i in range(n) if i not in fast]
    a_ss = a[np.ix_(slow, slow)]
    a_sf = a[np.ix_(slow, fast)]
    a_fs = a[np.ix_(fast, slow)]
    a_ff = a[np.ix_(fast, fast)]
    a_red = a_ss - a_sf @ np.linalg.solve(a_ff, a_fs)
    b_red = b[slow] - a_sf @ np.linalg.solve(a_ff, b[fast])
    return a_red, b_red


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series."""
    norm = float(np.abs(m).sum(axis=0).max())
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    x = m / (2.0 ** squarings)
    result = np.eye(m.shape[0])
    term = np.eye(m.shape[0])
    for k in range(1, 20):
        term = term @ x / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def discretize(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation over ``h`` seconds."""
    n, p = a.shape[0], b.shape[1]
    aug = np.zeros((n + p, n + p))
    aug[:n, :n] = a
    aug[:n, n:] = b
    e = expm(aug * h)
    return e[:n, :n], e[:n, n:]


def reduced_vertical_plant(h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """The residualised (z, v) plant, discretised for the control period."""
    a, b = vertical_model()
    a_red, b_red = residualize(a, b, fast=[2])
    return discretize(a_red, b_red, h)


def closed_loop_poles(h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """Discrete closed-loop poles of the altitude loop, (full, reduced).

    The controller state is the climb-rate integral; in the linear region
    e = -POS_KP_Z z - v, integral+ = integral + h e, a = VEL_KP_Z e +
    VEL_KI_Z integral+, T_c - m g = m a. "full" keeps the thrust lag state,
    "reduced" is the residualised model VerticalFlight runs.
    """
    kp, kv, ki, m = K.POS_KP_Z, K.VEL_KP_Z, K.VEL_KI_Z, K.MASS
    a, b = vertical_model()
    out = []
    for ad, bd in (discretize(a, b, h), reduced_vertical_plant(h)):
        n = ad.shape[0]
        # controller output as a row over (plant states..., integral)
        gain = np.zeros(n + 1)
        e_row = np.zeros(n + 1)
        e_row[0], e_row[1] = -kp, -1.0
        gain[:] = m * ((kv + ki * h) * e_row)
        gain[n] += m * ki
        cl = np.zeros((n + 1, n + 1))
        cl[:n, :n] = ad
        cl[:n, :] += bd @ gain[None, :]
        cl[n, :] = e_row * h
        cl[n, n] += 1.0
        out.append(np.linalg.eigvals(cl))
    return out[0], out[1]


# -- the stand-ins ----------------------------------------------------------------
class VerticalFlight(Component):
    """Reduced vertical closed loop: altitude, climb rate and thrust."""

    name = "vertical_flight"
    reads = ("sp_z", "motor_cut", "canopy")
    writes = ("altitude", "climb_rate", "thrust")
    params = ("cruise_alt",)
    rate = K.CONTROL_RATE
    feedthrough = False
    state = ("altitude", "climb_rate", "int_vz")

    def __init__(self) -> None:
        ad, bd = reduced_vertical_plant(CONTROL_DT)
        self.ad, self.bd = ad, bd
        (self._a00, self._a01), (self._a10, self._a11) = ad.tolist()
        self._b0, self._b1 = (float(v) for v in bd[:, 0])
        self.law = VerticalChannel(CONTROL_DT)
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.z = float(config["cruise_alt"])
        self.v = 0.0
        self.landed = False
        self.law.reset()
        out = self._out
        out["altitude"], out["climb_rate"] = self.z, 0.0
        out["thrust"] = K.MASS * K.GRAVITY
        return out

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        if self.landed:
            return None
        out = self._out
        if bus["motor_cut"] < 0.5:
            thrust = vertical_thrust(self.law.accel(bus["sp_z"], self.z, self.v, False))
            u = thrust - K.MASS * K.GRAVITY
            z, v = self.z, self.v
            self.z = self._a00 * z + self._a01 * v + self._b0 * u
            self.v = self._a10 * z + self._a11 * v + self._b1 * u
        else:
            thrust = 0.0
            self._fall(bus["canopy"])
        out["altitude"], out["climb_rate"], out["thrust"] = self.z, self.v, thrust
        return out

    def _fall(self, canopy: float) -> None:
        dt = CONTROL_DT / PHYSICS_SUBSTEPS
        inv_m = 1.0 / K.MASS
        ck = canopy * K.CANOPY_K
        z, v = self.z, self.v
        for _ in range(PHYSICS_SUBSTEPS):
            drag = (K.BODY_DRAG + ck * abs(v)) * v
            v += (-K.GRAVITY - drag * inv_m) * dt
            z += v * dt
            if z <= 0.0:
                z, v = 0.0, 0.0
                self.landed = True
                break
        self.z, self.v = z, v


class ReducedModes(Component):
    """The mode machine on Q_phi = {GOTO, PARACHUTE}.

    Starts airborne in GOTO holding ``cruise_alt``; ``chute_cmd`` switches to
    PARACHUTE for good. Mode codes are the full mission's. Like the mission
    manager it is not feedthrough (the mode is its state), which breaks the
    cycle with the emergency controller the same way.
    """

    name = "reduced_modes"
    reads = ("chute_cmd",)
    writes = ("mode", "sp_z")
    params = ("cruise_alt",)
    rate = K.CONTROL_RATE
    feedthrough = False
    state = ("mode",)

    def __init__(self) -> None:
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self._out["mode"] = GOTO
        self._out["sp_z"] = float(config["cruise_alt"])
        return self._out

    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        if self._out["mode"] == GOTO and bus["chute_cmd"] >= 0.5:
            self._out["mode"] = PARACHUTE
            return self._out
        return None
