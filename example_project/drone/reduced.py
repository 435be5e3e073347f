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
The full model's vertical channel, around level hover, has three states: the
altitude z, the climb rate v and the rotor speed w (the same on the four
rotors; at level flight with no torque demand the mixer splits the total
thrust command T_c evenly, row 1 of its allocation matrix). Written with the
airframe's own force and motor models (``airframe.Airframe``)::

    z' = v
    v' = (4 KF w^2 cos(roll) cos(pitch) - m g - c_d v) / m     (c_d = BODY_DRAG)
    w' = (w_c - w) / tau_m,   w_c = sqrt(T_c / (4 KF))          (tau_m = MOTOR_TAU)

``vertical_dynamics`` is this right-hand side, with inputs (T_c, roll,
pitch). ``vertical_model`` linearises it at hover, x0 = (z0, 0, HOVER_W),
u0 = (m g, 0, 0), with ``pytest_cpsprop.reduction.linearize`` (central
differences; hover is checked to be an equilibrium). The Jacobian columns of
roll and pitch come out zero -- the derivative of cos(roll) cos(pitch) at
level flight -- so at first order the attitude loop is decoupled from the
vertical channel and only the T_c input is kept. With w0 = HOVER_W, so that
4 KF w0^2 = m g, the linear model in deviations from hover is::

        [0    1       0         ]       [0                ]
    A = [0  -c_d/m   8 KF w0 / m]   B = [0                ]    u = T_c - m g
        [0    0     -1/tau_m    ]       [1/(8 KF w0 tau_m)]

(``tests/test_example_flight.py`` checks the linearisation against these
entries.) tau_m = 0.03 s (open-loop pole -1/tau_m = -33 rad/s, a closed-loop
pole near -27 rad/s) against the altitude loop's poles near -0.25 and
-2.3 +/- 0.8j rad/s (-0.25 and -2.0 +/- 0.9j once reduced;
``closed_loop_poles``, mapped from the discrete poles by s = ln(z) / h): the
rotor state is fast. Residualising it (singular perturbation, w' = 0:
``pytest_cpsprop.reduction.residualize``) is the static condensation of the
fast block, the same Schur complement as K~ = Kpp - Kpi Kii^-1 Kip in the
paper::

    A~ = A_ss - A_sf A_ff^-1 A_fs      B~ = B_s - A_sf A_ff^-1 B_f

which gives z' = v, m v' = (T_c - m g) - c_d v: the rotor gain 8 KF w0 and
its inverse cancel, and what is left is Newton's law with the commanded
thrust. That continuous model is discretised exactly for the zero-order hold
of the 48 Hz flight software (``StateSpace.discretize``: the matrix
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
compares the closed loop with and without the rotor state;
``example_project/fidelity.py`` measures the difference against the full
PyBullet model on the parachute property's signals.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from pytest_cpsprop.errors import ReductionError
from pytest_cpsprop.reduction import StateSpace, linearize, residualize
from pytest_cpsprop.system import Component

from . import constants as K
from .constants import GOTO, PARACHUTE
from .flight import VerticalChannel, vertical_thrust

CONTROL_DT = 1.0 / K.CONTROL_RATE
PHYSICS_SUBSTEPS = int(round(K.PHYSICS_RATE / K.CONTROL_RATE))

#: states and inputs of the vertical channel, in the order of the matrices
VERTICAL_STATES = ("z", "v", "w")
VERTICAL_INPUTS = ("T_c", "roll", "pitch")


# -- the derivation ----------------------------------------------------------------
def vertical_dynamics(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Right-hand side of the full vertical channel, x = (z, v, w), u = (T_c, roll, pitch)."""
    _, v, w = x
    thrust_cmd, roll, pitch = u
    lift = 4.0 * K.KF * w * w * math.cos(roll) * math.cos(pitch)
    w_cmd = math.sqrt(max(thrust_cmd, 0.0) / (4.0 * K.KF))
    return np.array([v,
                     (lift - K.MASS * K.GRAVITY - K.BODY_DRAG * v) / K.MASS,
                     (w_cmd - w) / K.MOTOR_TAU])


def hover_point(z0: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The operating point (x0, u0): level hover at altitude ``z0``."""
    return (np.array([z0, 0.0, K.HOVER_W]),
            np.array([K.MASS * K.GRAVITY, 0.0, 0.0]))


def linearized_channel() -> StateSpace:
    """The vertical channel linearised at hover, all three inputs kept."""
    x0, u0 = hover_point()
    return linearize(vertical_dynamics, x0, u0, state_names=VERTICAL_STATES,
                     input_names=VERTICAL_INPUTS, equilibrium_tol=1e-9)


def vertical_model() -> StateSpace:
    """Linearised full vertical channel: x = (z, v, w), u = T_c - m g.

    The attitude inputs are dropped after checking that they do not enter
    at first order (their Jacobian columns are zero at level hover).
    """
    lin = linearized_channel()
    attitude = np.abs(lin.B[:, 1:]).max()
    if attitude > 1e-9:
        raise ReductionError(f"roll or pitch enters the linearised vertical channel "
                             f"(|dv'/d angle| up to {attitude:.3g}): it is not "
                             f"decoupled from the attitude loop at this point")
    return StateSpace(lin.A, lin.B[:, :1], lin.C, lin.D[:, :1],
                      state_names=lin.state_names, input_names=("T_c",),
                      output_names=lin.output_names)


def reduced_vertical_model() -> StateSpace:
    """The (z, v) model: the rotor speed residualised (w' = 0)."""
    return residualize(vertical_model(), keep=("z", "v"))


def reduced_vertical_plant(h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """The residualised (z, v) plant, discretised for the control period."""
    return reduced_vertical_model().discretize(h)


def closed_loop_poles(h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """Discrete closed-loop poles of the altitude loop, (full, reduced).

    The controller state is the climb-rate integral; in the linear region
    e = -POS_KP_Z z - v, integral+ = integral + h e, a = VEL_KP_Z e +
    VEL_KI_Z integral+, T_c - m g = m a. "full" keeps the rotor lag state,
    "reduced" is the residualised model VerticalFlight runs.
    """
    kp, kv, ki, m = K.POS_KP_Z, K.VEL_KP_Z, K.VEL_KI_Z, K.MASS
    full = vertical_model()
    out = []
    for model in (full, residualize(full, keep=("z", "v"))):
        ad, bd = model.discretize(h)
        n = ad.shape[0]
        # controller output as a row over (plant states..., integral); the
        # plant states start with z and v in both models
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
