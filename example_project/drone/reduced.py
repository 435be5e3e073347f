r"""The reduced stand-in for the parachute property's surrogate.

One component replaces part of the full model when a property needs only
``battery``, ``altitude``, the mode and the parachute signals (the mode
machine is reduced to Q_phi = {GOTO, PARACHUTE} by the plugin itself, from
the mission manager's declaration: ``pytest_cpsprop.modes``):

``VerticalFlight`` (stands in for ``airframe``)
    The vertical closed loop -- altitude controller, attitude loop, mixer,
    rotors, rigid body -- reduced to the altitude and climb rate, plus a
    horizontal point mass flying the patrol, for the thrust that horizontal
    flight costs (the battery integrates it). Derived below from the full
    model's constants and control laws; nothing is tuned by hand.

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
position controller's own vertical law (``flight.PositionLaw``: the
POS_KP_Z, VEL_KP_Z, VEL_KI_Z gains and the climb / sink / acceleration
limits) and thrust limits (MIN_THRUST and MAX_TOTAL_THRUST = 4 KF W_MAX^2,
the mixer's). The discretised plant keeps the structure of a double
integrator with drag, z+ = z + a01 v + b0 u, v+ = a11 v + b1 u
(``plant_coefficients`` checks it).

The horizontal channel: the thrust of flying the patrol
------------------------------------------------------
The vertical channel alone sees only the thrust that holds altitude, m g.
The full model also flies the survey square, and its position controller
asks for the thrust vector f = m (a_des + g e_z), whose horizontal part pays
for the body drag in the air-relative velocity and for the accelerations at
the corners. Its norm is what the rotors produce and what the battery
integrates: in the full model the mean thrust over the mission is 0.9 %
above hover on a 200 m square in still air, 1.9 % on a 50 m square and 6.4 %
on a 10 m square in 8 m/s wind, and the power goes as T^1.5.
``VerticalFlight`` therefore also flies the patrol with a horizontal point
mass, built from the full model's own pieces:

* The airframe's translational dynamics, all three axes, are
  ``m p'' = T b3 - m g e_z - c_d (p' - w)``, with b3 the body z axis,
  ``c_d = BODY_DRAG`` the same on every axis and ``w = (w_x, w_y, 0)`` the
  constant wind of ``airframe.wind_vector(wind_speed, wind_dir)``.
* The attitude loop is kept, linearised. With the rotor lag residualised
  the rotors' force would be T_c f / |f|, the command itself; but the body
  tilts towards the commanded direction through the attitude controller, the
  body's inertia and the rotors' lag, and in the corners that lag costs
  thrust: the position loop asks for more acceleration for longer, and the
  altitude loop holds the vertical force while the tilt overshoots. Per
  horizontal axis, at hover (``tilt_axis_model``): the force is m g tilt,
  I tilt'' = torque - BODY_ROT_DRAG tilt', and the torque, a difference of
  rotor thrusts, follows its command through MOTOR_TAU. That plant is
  discretised exactly for the 48 Hz zero-order hold and closed with
  ``flight.AttitudeController``'s own law and gains (``tilt_loop``): poles
  near -10.7 +/- 16.5j, -6.3 and -0.32 rad/s (the last the controller's
  integral), faster than the horizontal loop's but not by enough to drop
  (the stride below is 0.229 s). Over a horizontal step the command is held,
  so the loop's ``stride`` periods compose into one linear map
  (``tilt_stride``), exact for the linearised loop. The tilt command is
  f_x / (m g) (the position controller's pitch set point atan(f_x / f_z),
  linearised).
* Each horizontal axis is then ``x' = v_x``, ``m v_x' = (m g tilt_x +
  c_d w_x) - c_d v_x``: the residualised vertical plant, with the rotors'
  horizontal force plus the wind's in place of ``T_c - m g`` (the drag is
  isotropic), and the tilt from the attitude loop above. The two axes share
  one linear model, so the stand-in carries each state as x + i y.
* ``a_des``, f and T_c come from the position controller's own law,
  ``flight.PositionLaw``, the law ``position_ctrl`` runs: horizontally
  ``POS_KP_XY``, ``MAX_SPEED_XY``, ``VEL_KP_XY``, ``VEL_KI_XY``,
  ``VEL_I_LIMIT``, ``MAX_ACCEL_XY`` towards the current waypoint; vertically
  the gains above towards ``sp_z``; the tilt limit ``MAX_TILT`` and the
  thrust limits. The waypoints are the mission's
  (``flight.patrol_waypoints(waypoint_dist)``, flown in a loop as the mission
  flies them when started airborne), switched when ``flight.waypoint_reached``
  holds for the model's own position and altitude, as in ``mission``.
* The horizontal loop is slow: its poles in the linear region
  (``horizontal_poles``) are -1 +/- 0.89j and -0.2 rad/s, the fastest of
  magnitude 1.34 rad/s. A digital loop behaves like its continuous one when
  it samples its fastest mode some 20 times per period (the rule of thumb of
  sampling at 20 times the bandwidth), here every 0.234 s, so the channel
  steps every ``horizontal_stride()`` = 11 control periods (0.229 s): the
  law with that period (``flight.horizontal_law``, the same gains and
  limits) on the state at the start of the step, the acceleration held over
  it, the point mass discretised exactly for that hold. The vertical channel
  keeps the control rate, and in level cruise (z at its set point, at rest)
  it stays exactly there, so a run of the surrogate computes 271
  horizontal steps for its 2 977 control periods. A law held over 0.229 s
  acts later than the 48 Hz law it stands for (on average half a step), and
  that delay alone would cost as much thrust as the tilt lag; so the law,
  and the mission's waypoint check, are evaluated on the state predicted for
  the middle of the step (the point mass under the force at its start): the
  midpoint rule.

No gain is new and none is fitted; the drag compensation is not a formula of
its own but what the velocity integrators settle to, as in the full
controller. In steady flight at ground velocity V, m a_des = c_d (V - w), so
``T_c = sqrt((m g)^2 + (c_d |V - w|)^2)``; in the corners |a_des| reaches
``MAX_ACCEL_XY`` and T_c up to m sqrt(g^2 + 4^2), 8 % above hover. The
thrust written for the battery is the rotors' thrust along their actual
tilt (``along_tilt``): the altitude loop keeps the vertical force at f_z, so
the thrust is sqrt(f_z^2 + F_h^2) with F_h the horizontal force the tilt
gives, its square averaged over the step by the trapezoid of its two ends.

Under ``motor_cut`` the rotors give no thrust and the model is nonlinear
(canopy drag F = canopy * 0.5 rho Cd A |v_air| v_air, the airframe's model,
on the three-dimensional air-relative velocity v_air = p' - w)::

    m p'' = -m g e_z - (c_d + canopy * CANOPY_K |v_air|) v_air

integrated once per control period: with the drag rate
k = (c_d + canopy CANOPY_K |v_air|) / m frozen at its midpoint value, the
equation is linear and solved exactly (``_fall``). Under a full canopy at
its terminal velocity k is 2.1 /s ((BODY_DRAG + CANOPY_K TERMINAL_VELOCITY)
/ MASS), so it changes little in 1/48 s; compared with the five Euler
sub-steps PyBullet takes, the descent stays within 0.11 m of the full
model's (``pytest tests/test_example_flight.py -k tracks -s``). The horizontal air speed at the cut
(cruise speed, wind) adds to the canopy drag until the vehicle drifts with
the wind, as in the full model. On touching the ground the model stops, as
the airframe does.

What the reduction leaves out, and so where the surrogate differs from the
full model: the motor transients in the vertical channel, the attitude
loop's nonlinearity (the tilt reaches 22 degrees in the corners, and the
linear model is taken at hover) and what the midpoint rule and the
trapezoid miss within a 0.229 s step. Over a minute its charge ends
0.00001 higher than the full model's on a 50 m square in still air and
0.00007 on a 10 m square in 8 m/s wind (0.00007 and 0.00039 before the tilt
lag: ``pytest tests/test_example_flight.py -k tracks -s``; the table by
patrol size is in docs/reduction.md, from ``python
example_project/battery_drift.py``); its path stays within 0.2 m and 1 m of
the full model's; the altitude dips while the tilt settles; and after a cut
the full model tumbles and its rotors spin down over a few hundredths of a
second. ``closed_loop_poles``
compares the altitude loop with and without the rotor state;
``example_project/fidelity.py`` measures the difference against the full
PyBullet model on the parachute property's signals.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from pytest_cpsprop.errors import ReductionError
from pytest_cpsprop.reduction import StateSpace, linearize, residualize
from pytest_cpsprop.skipping import Flowing, Forecast

from . import constants as K
from .airframe import airspeed, wind_vector
from .flight import (
    AttitudeController,
    PositionLaw,
    force,
    patrol_waypoints,
)

CONTROL_DT = 1.0 / K.CONTROL_RATE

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


def plant_coefficients(h: float = CONTROL_DT) -> tuple[float, float, float, float]:
    """(a01, a11, b0, b1) of the discretised (z, v) plant, one control period.

    z' = v makes the exact discretisation [[1, a01], [0, a11]]: checked here,
    so that the stand-in can step z+ = z + a01 v + b0 u, v+ = a11 v + b1 u
    without the products by 1 and 0.
    """
    ad, bd = reduced_vertical_plant(h)
    if abs(ad[0, 0] - 1.0) > 1e-12 or abs(ad[1, 0]) > 1e-12:
        raise ReductionError(f"the discretised (z, v) plant is not a double integrator "
                             f"with drag: {ad.tolist()}")
    return float(ad[0, 1]), float(ad[1, 1]), float(bd[0, 0]), float(bd[1, 0])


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


def horizontal_poles() -> np.ndarray:
    """Poles (rad/s) of the horizontal loop in its linear region.

    Per axis, the state (x, v, integral) with the set point at the origin:
    x' = v, v' = a - (c_d / m) v, integral' = -POS_KP_XY x - v and
    a = VEL_KP_XY (-POS_KP_XY x - v) + VEL_KI_XY integral.
    """
    kp, kv, ki = K.POS_KP_XY, K.VEL_KP_XY, K.VEL_KI_XY
    a = np.array([[0.0, 1.0, 0.0],
                  [-kv * kp, -kv - K.BODY_DRAG / K.MASS, ki],
                  [-kp, -1.0, 0.0]])
    return np.linalg.eigvals(a)


#: samples per period of the fastest mode that a digital loop needs to behave
#: like its continuous one (the rule of thumb of 20 times the bandwidth)
SAMPLES_PER_PERIOD = 20


def horizontal_stride(h: float = CONTROL_DT) -> int:
    """Control periods per step of the reduced horizontal channel.

    The largest whole number of control periods that still samples the
    horizontal loop's fastest mode ``SAMPLES_PER_PERIOD`` times per period.
    """
    fastest = float(np.abs(horizontal_poles()).max())
    return max(1, int(2.0 * math.pi / (SAMPLES_PER_PERIOD * fastest) / h))


# -- the tilt lag in the horizontal channel -------------------------------------------
#: states of one horizontal axis with the attitude loop kept: position, velocity,
#: tilt (pitch for x, minus roll for y), tilt rate, the rotors' torque, and the
#: attitude controller's integral of the tilt error
TILT_STATES = ("x", "v", "tilt", "rate", "torque", "integral")


def tilt_axis_model() -> StateSpace:
    """One horizontal axis of the airframe with its attitude dynamics, at hover.

    States (x, v, tilt, rate, torque), inputs (torque command, wind force
    c_d w_x). Linearised at level hover, where the thrust is m g: the
    horizontal force is m g sin(tilt) ~ m g tilt; the body turns under the
    rotors' torque against its rotational drag, I rate' = torque -
    BODY_ROT_DRAG rate; the torque is a difference of rotor thrusts, and each
    thrust KF w^2 follows its command through the motor lag, which at hover is
    first order in the thrust with MOTOR_TAU. The x and y axes are the same
    (Ixx = Iyy, isotropic drag).
    """
    ixx, iyy, _ = K.INERTIA
    if abs(ixx - iyy) > 1e-12 * ixx:
        raise ReductionError(f"the two horizontal axes differ (Ixx {ixx}, Iyy {iyy}): "
                             f"one tilt model does not serve both")
    m, g, c, tau = K.MASS, K.GRAVITY, K.BODY_DRAG, K.MOTOR_TAU
    a = np.array([[0.0, 1.0, 0.0, 0.0, 0.0],
                  [0.0, -c / m, g, 0.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0, 0.0],
                  [0.0, 0.0, 0.0, -K.BODY_ROT_DRAG / iyy, 1.0 / iyy],
                  [0.0, 0.0, 0.0, 0.0, -1.0 / tau]])
    b = np.array([[0.0, 0.0], [0.0, 1.0 / m], [0.0, 0.0], [0.0, 0.0], [1.0 / tau, 0.0]])
    return StateSpace(a, b, np.eye(5), np.zeros((5, 2)),
                      state_names=TILT_STATES[:5], input_names=("torque_cmd", "wind_force"))


def tilt_loop(h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """(M, N): one control period of an axis under the attitude controller.

    ``s+ = M s + N (tilt_cmd, wind_force)`` on s = TILT_STATES. The plant of
    ``tilt_axis_model`` is discretised exactly for the zero-order hold of the
    48 Hz flight software and closed with ``flight.AttitudeController``'s own
    law and gains, in its linear region (integral not at its bound): e = tilt -
    tilt_cmd, integral+ = integral + h e, torque_cmd = -kp e - kd rate - ki
    integral+.
    """
    ctrl = AttitudeController()
    kp, kd, ki = ctrl.kp[1], ctrl.kd[1], ctrl.ki[1]
    ad, bd = tilt_axis_model().discretize(h)
    integral_row = np.array([0.0, 0.0, h, 0.0, 0.0, 1.0])   # integral+ over s
    integral_in = np.array([-h, 0.0])                     # ... over the inputs
    torque_row = np.array([0.0, 0.0, -kp, -kd, 0.0, 0.0]) - ki * integral_row
    torque_in = np.array([kp, 0.0]) - ki * integral_in
    m_cl = np.zeros((6, 6))
    n_cl = np.zeros((6, 2))
    m_cl[:5, :5] = ad
    m_cl[:5, :] += np.outer(bd[:, 0], torque_row)
    n_cl[:5, :] = np.outer(bd[:, 0], torque_in)
    n_cl[:5, 1] += bd[:, 1]
    m_cl[5, :], n_cl[5, :] = integral_row, integral_in
    return m_cl, n_cl


def tilt_stride(periods: int, h: float = CONTROL_DT) -> tuple[np.ndarray, np.ndarray]:
    """``periods`` control periods of ``tilt_loop`` with the inputs held:
    (M^n, (I + M + ... + M^(n-1)) N)."""
    m_cl, n_cl = tilt_loop(h)
    power, total = np.eye(6), np.zeros((6, 6))
    for _ in range(periods):
        total += power
        power = m_cl @ power
    return power, total @ n_cl


def patrol_coefficients(periods: int) -> tuple[float, ...]:
    """The constants of ``patrol_step`` for a step of ``periods`` control periods.

    First the point mass over half a step under a held force (from
    ``plant_coefficients``, the force being m g tilt + wind), then the rows
    of ``tilt_stride`` without their zeros. The entries at ``WIND_ENTRIES``
    multiply the wind force, which ``with_wind`` folds in once per run. The
    zeros are checked: the point mass does not enter the attitude states, the
    position not the velocity, the wind only the point mass.
    """
    m_n, n_n = tilt_stride(periods)
    if (np.abs(m_n[1:, 0]).max() > 0.0 or np.abs(m_n[2:, 1]).max() > 0.0
            or np.abs(n_n[2:, 1]).max() > 0.0 or m_n[0, 0] != 1.0):
        raise ReductionError("the tilt stride map couples the point mass into the "
                             "attitude states")
    a01, a11, b0, b1 = plant_coefficients(0.5 * periods * CONTROL_DT)
    rows = [(*m_n[i, first:], n_n[i, 0], *((n_n[i, 1],) if i < 2 else ()))
            for i, first in ((0, 0), (1, 1), (2, 2), (3, 2), (4, 2), (5, 2))]
    return tuple(float(c) for c in (a01, b0 * _WEIGHT, b0, a11, b1 * _WEIGHT, b1,
                                    *(c for row in rows for c in row)))


#: where ``patrol_coefficients`` holds the wind force's coefficients
WIND_ENTRIES = (2, 5, 13, 20)


def with_wind(coefficients: tuple[float, ...], wind_force: complex) -> tuple[Any, ...]:
    """``patrol_coefficients`` with the (constant) wind force folded in."""
    return tuple(c * wind_force if i in WIND_ENTRIES else c
                 for i, c in enumerate(coefficients))


# -- the stand-ins ----------------------------------------------------------------
class VerticalFlight(Flowing):
    """Reduced flight: altitude, climb rate and the thrust of flying the patrol.

    The vertical closed loop of the derivation above, plus the horizontal
    point mass, tilted through the attitude loop, that flies the mission's
    patrol square so that ``thrust`` is what the full model's rotors give:
    the vertical force f_z and the horizontal force the tilt actually
    produces (``patrol_step``, ``along_tilt``). It writes only the vertical
    signals: the horizontal state stays inside (nothing in a parachute slice
    reads a position), so the slice keeps dropping the control chain.

    The vertical channel steps every control period, the horizontal one every
    ``horizontal_stride()`` periods (``stride``), holding its acceleration in
    between. ``forecast`` gives the scheduler whole stretches: in level
    cruise (the altitude at its set point and at rest) the vertical channel
    stays exactly where it is, so only the horizontal steps are computed; a
    fall is stepped on the spot; climbs and descents are left to ``step``.
    """

    name = "vertical_flight"
    reads = ("sp_z", "motor_cut", "canopy")
    writes = ("altitude", "climb_rate", "thrust", "airspeed")
    params = ("cruise_alt", "waypoint_dist", "wind_speed", "wind_dir")
    rate = K.CONTROL_RATE
    feedthrough = False
    state = ("altitude", "climb_rate", "int_vz", "x", "y", "vx", "vy", "int_vx", "int_vy",
             "waypoint_index", "tilt_x", "tilt_rate_x", "torque_x", "int_tilt_x",
             "tilt_y", "tilt_rate_y", "torque_y", "int_tilt_y")

    def __init__(self) -> None:
        self.stride = horizontal_stride(CONTROL_DT)
        self._plant = plant_coefficients(CONTROL_DT)
        self.law = PositionLaw(CONTROL_DT)      # the vertical channel's
        self._dt_xy = self.stride * CONTROL_DT   # the horizontal channel's period
        self._coefficients = patrol_coefficients(self.stride)
        self._out = dict.fromkeys(self.writes, 0.0)

    def reset(self, config: Mapping[str, Any]) -> Mapping[str, float]:
        self.cruise_alt = float(config["cruise_alt"])
        self.z = self.cruise_alt
        self.v = 0.0
        # the horizontal channel (``patrol_step``): level hover over home, at rest
        self.xy = (0j, 0j, 0.0, 0.0, 0.0, 0.0, 0, 0.0, 0j, 0j, 0j, 0j)
        self.phase = 0                 # control periods since the last horizontal step
        self.waypoints = patrol_waypoints(config["waypoint_dist"])
        self.wind = wind_vector(float(config["wind_speed"]), float(config["wind_dir"]))
        # the wind enters each horizontal axis as a constant force c_d w
        wind_force = K.BODY_DRAG * complex(*self.wind)
        self._patrol = (self.waypoints, self.cruise_alt, self._dt_xy,
                        with_wind(self._coefficients, wind_force))
        self.landed = False
        self.law.reset()
        out = self._out
        out["altitude"], out["climb_rate"] = self.z, 0.0
        out["thrust"] = K.MASS * K.GRAVITY
        out["airspeed"] = self._airspeed()
        return out

    # -- one control period -------------------------------------------------------
    def step(self, t: float, bus: Mapping[str, float]) -> Mapping[str, float] | None:
        if self.landed:
            return None
        out = self._out
        if bus["motor_cut"] < 0.5:
            az = self.law.vertical(bus["sp_z"], self.z, self.v, False)
            if self.phase == 0:
                self.xy, _ = patrol_step(self.xy, self.z, az, self._patrol)
            fz = force(self.xy[2], self.xy[3], az)[2]
            fh2 = self.xy[7]
            thrust = along_tilt(fz, fh2)
            if thrust == K.MIN_THRUST or thrust == K.MAX_TOTAL_THRUST:
                # possibly clipped: the rotors give that thrust along their
                # actual tilt, whose horizontal part is held since the
                # channel's last step, so only the vertical part is rescaled
                fz *= thrust / math.sqrt(fh2 + fz * fz)
            a01, a11, b0, b1 = self._plant
            u = fz - _WEIGHT
            z, v = self.z, self.v
            self.z = z + a01 * v + b0 * u
            self.v = a11 * v + b1 * u
            self.phase = (self.phase + 1) % self.stride
        else:
            thrust = 0.0
            self._set_fall(_fall(self._fall_state(), bus["canopy"], self.wind))
        out["altitude"], out["climb_rate"], out["thrust"] = self.z, self.v, thrust
        out["airspeed"] = self._airspeed()
        return out

    def _airspeed(self) -> float:
        """The air-relative speed of the point mass (the battery's airflow)."""
        v = self.xy[1]
        return airspeed(v.real, v.imag, self.v, self.wind)

    @property
    def x(self) -> float:
        return self.xy[0].real

    @property
    def y(self) -> float:
        return self.xy[0].imag

    def _fall_state(self) -> tuple[float, ...]:
        p, v = self.xy[0], self.xy[1]
        return p.real, p.imag, self.z, v.real, v.imag, self.v

    def _set_fall(self, state: tuple[float, ...]) -> None:
        x, y, self.z, vx, vy, self.v = state
        self.xy = (complex(x, y), complex(vx, vy), *self.xy[2:])
        if self.z <= 0.0:
            self.landed = True

    # -- whole stretches ------------------------------------------------------------
    def forecast(self, t: np.ndarray, inputs: Mapping[str, np.ndarray]) -> Forecast | None:
        n = len(t)
        if self.landed:
            return Forecast(self._held(n, 0.0), _nothing)
        cut = inputs["motor_cut"] >= 0.5
        if cut.all():
            return self._forecast_fall(inputs["canopy"])
        if (not cut.any() and self.v == 0.0 and self.law.iz == 0.0
                and (inputs["sp_z"] == self.z).all()):
            return self._forecast_cruise(n)
        return None

    def _held(self, n: int, thrust: float) -> dict[str, np.ndarray]:
        return {"altitude": np.full(n, self.z), "climb_rate": np.full(n, self.v),
                "thrust": np.full(n, thrust), "airspeed": np.full(n, self._airspeed())}

    def _forecast_cruise(self, n: int) -> Forecast | None:
        """Level cruise: az = 0 and the altitude never moves, so only the
        horizontal steps are computed, each thrust held for its periods.

        In ``step`` the same state gives az = 0.0 exactly and u = fz - m g =
        0.0, so z and v stay bit for bit; a clipped thrust would move them,
        and is left to ``step``.
        """
        xy, z, patrol = self.xy, self.z, self._patrol
        first = (self.stride - self.phase) % self.stride    # periods on the held command
        steps = 0 if n <= first else 1 + (n - 1 - first) // self.stride
        held = [along_tilt(force(xy[2], xy[3], 0.0)[2], xy[7])] if first else []
        states, thrusts = patrol_steps(xy, z, 0.0, patrol, steps)
        thrusts = held + thrusts
        if K.MIN_THRUST in thrusts or K.MAX_TOTAL_THRUST in thrusts:
            return None
        counts = [first] * bool(first) + [self.stride] * steps
        outputs = self._held(n, 0.0)
        outputs["thrust"] = np.repeat(thrusts, counts)[:n]
        # airspeed() of each step's velocity, on arrays: the same operations
        # in the same order, so the same numbers
        velocity = np.array([s[1] for s in states], dtype=complex)
        ax, ay = velocity.real - self.wind[0], velocity.imag - self.wind[1]
        speeds = np.sqrt(ax * ax + ay * ay + self.v * self.v)
        if first:
            speeds = np.concatenate(([self._airspeed()], speeds))
        outputs["airspeed"] = np.repeat(speeds, counts)[:n]
        phase = self.phase

        def commit(m: int) -> None:
            done = 0 if m <= first else 1 + (m - 1 - first) // self.stride
            if done:
                self.xy = states[done - 1]
            self.phase = (phase + m) % self.stride

        return Forecast(outputs, commit)

    def _forecast_fall(self, canopy: np.ndarray) -> Forecast:
        """Unpowered: the fall stepped here, period by period, to the ground."""
        n = len(canopy)
        states = _falls(self._fall_state(), canopy.tolist(), self.wind)
        path = np.array(states).reshape(-1, 6)   # (x, y, z, vx, vy, vz) after each period
        z, v = path[:, 2], path[:, 5]
        # airspeed() of each state, on arrays: the same operations in order
        ax, ay = path[:, 3] - self.wind[0], path[:, 4] - self.wind[1]
        air = np.sqrt(ax * ax + ay * ay + v * v)
        if len(states) < n:   # landed: the rest is still
            rest = n - len(states)
            z = np.concatenate([z, np.full(rest, z[-1])])
            v = np.concatenate([v, np.full(rest, v[-1])])
            air = np.concatenate([air, np.full(rest, air[-1])])
        outputs = {"altitude": z, "climb_rate": v, "thrust": np.zeros(n), "airspeed": air}

        def commit(m: int) -> None:
            self._set_fall(states[min(m, len(states)) - 1])

        return Forecast(outputs, commit)


def patrol_step(xy: tuple, z: float, az: float, patrol: tuple) -> tuple[tuple, float]:
    """One step of the horizontal channel: the new state and the thrust
    (``patrol_steps`` for one step)."""
    states, thrusts = patrol_steps(xy, z, az, patrol, 1)
    return states[0], thrusts[0]


def patrol_steps(xy: tuple, z: float, az: float, patrol: tuple,
                 count: int) -> tuple[list[tuple], list[float]]:
    """``count`` steps of the horizontal channel at altitude ``z`` and vertical
    acceleration ``az``: waypoint, law, point mass with tilt lag.

    ``xy`` is the channel's state: position p, velocity v, the command held
    (ax, ay), the law's integrals ix, iy, the waypoint index, the mean square
    of the rotors' horizontal force over the last step (``fh2``), then the
    attitude states tilt, rate, torque and integral (``TILT_STATES``). The
    two axes share one linear model, so each linear state holds both as a
    complex number, x + i y: one complex product moves the two axes at once.
    ``patrol`` holds the constants: waypoints, cruise altitude, period, and
    the coefficients of ``patrol_coefficients`` for the run's wind.

    The law is evaluated once per step, on the state predicted for the middle
    of the step (the point mass under the force the rotors give at its start),
    its command held over the step: the midpoint rule, so that the law at the
    step's period acts like the 48 Hz law it stands for. The state then moves
    to the end of the step through the attitude loop (``tilt_stride``): the
    rotors' force follows the command with the tilt lag. Returns the state
    after each step and the thrust at vertical acceleration ``az`` over it.

    This is the surrogate's hot loop: a cruise forecast takes some 270 steps
    in one call. The state stays in local variables from step to step, the
    constants are bound once, and the position controller's horizontal law
    and thrust vector (``flight.horizontal_law``, ``flight.force``) and the
    mission's ``flight.waypoint_reached`` are written out inline, operation
    for operation, so that each step costs no function calls;
    ``tests/test_example_flight.py`` checks the inline law against those
    functions bit for bit, clipped and unclipped.
    """
    p, v, _, _, ix, iy, index, _, t, q, g, j = xy
    waypoints, cruise_alt, dt, coefficients = patrol
    (hp, ht, hw, hv, hvt, hvw,
     _, pv, pt, pq, pg, pj, pc, pw, vv, vt, vq, vg, vj, vc, vw,
     tt, tq, tg, tj, tc, qt, qq, qg, qj, qc, gt, gq, gg, gj, gc,
     jt, jq, jg, jj, jc) = coefficients
    laps = len(waypoints)
    tx, ty = waypoints[index]
    # waypoint_reached: its altitude test does not change within the call
    level = abs(z - cruise_alt) <= 1.0
    # force(ax, ay, az): the vertical part and the tilt limit are az's alone
    fz = _MASS * (az + _GRAVITY)
    fh_max = fz * _TAN_MAX_TILT
    kp, kv, ki, speed_max, accel_max, lim = _HORIZONTAL_LAW
    hypot, sqrt, lo, hi = _hypot, _sqrt, K.MIN_THRUST, K.MAX_TOTAL_THRUST
    states: list[tuple] = []
    thrusts: list[float] = []
    keep, append = states.append, thrusts.append
    for _ in range(count):
        # the middle of the step, under the force the rotors give at its start
        pm, vm = p + hp * v + ht * t + hw, hv * v + hvt * t + hvw
        x, y = pm.real, pm.imag
        if level:
            dx, dy = x - tx, y - ty
            if dx * dx + dy * dy <= _WAYPOINT_RADIUS_SQ:
                index = (index + 1) % laps
                tx, ty = waypoints[index]
        # horizontal_law(dt, tx, ty, x, y, vm.real, vm.imag, ix, iy)
        vsx = kp * (tx - x)
        vsy = kp * (ty - y)
        speed = hypot(vsx, vsy)
        if speed > speed_max:
            k = speed_max / speed
            vsx *= k
            vsy *= k
        ex, ey = vsx - vm.real, vsy - vm.imag
        ix += ex * dt
        ix = -lim if ix < -lim else lim if ix > lim else ix
        iy += ey * dt
        iy = -lim if iy < -lim else lim if iy > lim else iy
        ax = kv * ex + ki * ix
        ay = kv * ey + ki * iy
        accel = hypot(ax, ay)
        if accel > accel_max:
            k = accel_max / accel
            ax *= k
            ay *= k
        # force(ax, ay, az), its horizontal part
        fx, fy = _MASS * ax, _MASS * ay
        fh = hypot(fx, fy)
        if fh > fh_max:
            k = fh_max / fh
            fx *= k
            fy *= k
        c = complex(fx, fy) * _PER_WEIGHT        # the tilt command of both axes
        t1 = tt * t + tq * q + tg * g + tj * j + tc * c
        # the trapezoid of the squared tilt over the step, as a force
        fh2 = _WEIGHT_SQ_HALF * (t.real * t.real + t.imag * t.imag
                                 + t1.real * t1.real + t1.imag * t1.imag)
        p, v, t, q, g, j = (p + pv * v + pt * t + pq * q + pg * g + pj * j + pc * c + pw,
                            vv * v + vt * t + vq * q + vg * g + vj * j + vc * c + vw,
                            t1,
                            qt * t + qq * q + qg * g + qj * j + qc * c,
                            gt * t + gq * q + gg * g + gj * j + gc * c,
                            jt * t + jq * q + jg * g + jj * j + jc * c)
        keep((p, v, ax, ay, ix, iy, index, fh2, t, q, g, j))
        # along_tilt(fz, fh2)
        thrust = sqrt(fz * fz + fh2)
        append(lo if thrust < lo else hi if thrust > hi else thrust)
    return states, thrusts


def along_tilt(fz: float, fh2: float) -> float:
    """The rotors' thrust when their horizontal force has mean square ``fh2``
    and the vertical one is ``fz``, clipped as the mixer clips it.

    The altitude loop keeps the vertical force at ``fz`` whatever the tilt
    does, so the thrust is the norm of (horizontal force, fz) with the
    horizontal force the tilt actually gives, not the command's.
    """
    thrust = _sqrt(fz * fz + fh2)
    return (K.MIN_THRUST if thrust < K.MIN_THRUST else
            K.MAX_TOTAL_THRUST if thrust > K.MAX_TOTAL_THRUST else thrust)


_sqrt, _hypot = math.sqrt, math.hypot


def _nothing(m: int) -> None:
    """The commit of a forecast that changes no state."""


def _fall(state: tuple[float, ...], canopy: float,
          wind: tuple[float, float]) -> tuple[float, ...]:
    """One control period of unpowered flight (``_falls`` for one period)."""
    return _falls(state, (canopy,), wind)[0]


def _falls(state: tuple[float, ...], canopies: Sequence[float],
           wind: tuple[float, float]) -> list[tuple[float, ...]]:
    """Control periods of unpowered flight, one per canopy value, up to the
    ground, where it stops: the state after each period.

    ``state`` is (x, y, z, vx, vy, vz). On the air-relative velocity r =
    p' - w the model is r' = -g e_z - k r with the drag rate
    k = (c_d + canopy CANOPY_K |r|) / m. Over one period k is frozen at its
    value at the midpoint (taken from a half step at the starting rate), and
    the linear equation is solved exactly: r decays as e^(-k h) towards the
    terminal velocity -g/k e_z, and the position moves by its integral. One
    evaluation per period instead of a physics-rate Euler loop: the drag rate
    (at most about 4 /s under a full canopy) changes little within 1/48 s.
    A fall forecast takes some 150 periods in one call, the state in locals.
    """
    h, g, drag, m, per_canopy = CONTROL_DT, K.GRAVITY, K.BODY_DRAG, K.MASS, K.CANOPY_K
    sqrt, exp = math.sqrt, math.exp
    wx, wy = wind
    x, y, z, vx, vy, vz = state
    states: list[tuple[float, ...]] = []
    keep = states.append
    for canopy in canopies:
        ck = canopy * per_canopy
        rx, ry, rz = vx - wx, vy - wy, vz
        k = (drag + ck * sqrt(rx * rx + ry * ry + rz * rz)) / m
        e = exp(-0.5 * k * h)
        q = (1.0 - e) / k
        mx, my, mz = rx * e, ry * e, rz * e - g * q             # r at the midpoint
        k = (drag + ck * sqrt(mx * mx + my * my + mz * mz)) / m
        e = exp(-k * h)
        q = (1.0 - e) / k                                       # integral of e^(-k s)
        z += rz * q - g * (h - q) / k
        x, y = x + rx * q + wx * h, y + ry * q + wy * h
        if z <= 0.0:
            keep((x, y, 0.0, 0.0, 0.0, 0.0))
            break
        vx, vy, vz = rx * e + wx, ry * e + wy, rz * e - g * q
        keep((x, y, z, vx, vy, vz))
    return states


_WEIGHT = K.MASS * K.GRAVITY
_PER_WEIGHT = 1.0 / _WEIGHT
# the constants of the flight stack's laws that ``patrol_steps`` writes out
_MASS, _GRAVITY = K.MASS, K.GRAVITY
_TAN_MAX_TILT = math.tan(K.MAX_TILT)
_WAYPOINT_RADIUS_SQ = K.WAYPOINT_RADIUS ** 2
_HORIZONTAL_LAW = (K.POS_KP_XY, K.VEL_KP_XY, K.VEL_KI_XY, K.MAX_SPEED_XY, K.MAX_ACCEL_XY,
                   K.VEL_I_LIMIT / K.VEL_KI_XY)
_WEIGHT_SQ_HALF = 0.5 * _WEIGHT * _WEIGHT
