"""The brain's sensor front end: the latest reading of every device, as the brain uses it.

It keeps the last attitude, depth (and a depth rate), position and the vehicle's
velocity at the CO: the forward DVL's bottom track on the net moved from the
transducer to the CO with the gyro rates (v_CO = v_dvl - omega x r_dvl), else a
down-looking navigation DVL's; the DVL's water track likewise; and the nearest
returns of the forward DVL. What it does not know it says (``velocity_stale``),
so control can stop trusting a stale value.

The readings are one float array whose every slot has a name (``F[F_YAW]`` is the
heading), written and read by this module's compiled functions, which the compiled
engine calls too; :class:`SensorFrontEnd` owns one such array (and the last position
fix as a message).
"""

from __future__ import annotations

import math

import numpy as np

from netpen._jit import njit
from netpen.frames import rotation_from_euler
from netpen.messages import AttitudeMessage, DepthMessage, PositionMessage, VelocityMessage

VELOCITY_TIMEOUT_S = 1.0  # no velocity for longer: the surge and sway loops stop trusting it
DEPTH_RATE_TIME_S = 0.5  # the depth rate's low-pass time constant


@njit
def depth_rate_update(rate_mps: float, last_m: float, last_t_s: float, depth_m: float, t_s: float) -> float:
    """The depth rate low-passed over DEPTH_RATE_TIME_S from a new depth reading.

    Parameters
    ----------
    rate_mps : float
        The filtered rate so far, m/s.
    last_m, last_t_s : float
        The previous reading, m and s.
    depth_m, t_s : float
        The new reading, m and s.

    Returns
    -------
    float
        The filtered rate, m/s (unchanged for a reading not newer than the last).
    """
    if t_s <= last_t_s:
        return rate_mps
    raw = (depth_m - last_m) / (t_s - last_t_s)
    k = min(1.0, (t_s - last_t_s) / DEPTH_RATE_TIME_S)
    return rate_mps + k * (raw - rate_mps)


# -- the readings: one float array, a name for every slot -----------------------------------------
(
    F_ATT_T, F_ROLL, F_PITCH, F_YAW, F_P, F_Q, F_R, F_HAVE_ATT,  # the last attitude (rad, rad/s)
    F_DEPTH_T, F_DEPTH, F_HAVE_DEPTH, F_DEPTH_RATE,  # the last depth (m) and its low-passed rate (m/s)
    F_VX, F_VY, F_VZ, F_VEL_T,  # velocity over ground at the CO, {b}, m/s, and its time (-inf: none)
    F_WX, F_WY, F_WZ, F_HAVE_WATER,  # velocity through the water at the CO, {b}, m/s
    F_CLOSEST,  # the second-nearest valid DVL return along the boresight, from the CO, m (NaN: none)
    F_NORTH, F_EAST, F_HAVE_POS,  # the last position fix, m, NED, and whether one has come
    F_HITS_T,  # the time of the last ping's beam hits, s (the safety floor's raw returns)
) = range(25)  # fmt: skip
F_HIT_X = 25  # the last ping's hit points, x (ahead) and y (starboard) in {b}, m, [4] each (NaN: invalid)
F_HIT_Y = 29
F_SIZE = 33


def front_state() -> np.ndarray:
    """Readings of a front end that has heard nothing: no attitude or depth, zero velocity that
    is stale, no water track, no return.

    Returns
    -------
    numpy.ndarray, shape (F_SIZE,)
        The readings; slots named by the ``F_*`` constants.
    """
    F = np.zeros(F_SIZE)
    F[F_VEL_T] = -math.inf
    F[F_CLOSEST] = F[F_NORTH] = F[F_EAST] = F[F_HITS_T] = math.nan
    F[F_HIT_X:F_SIZE] = math.nan
    return F


@njit
def front_attitude(F, t_s, roll_rad, pitch_rad, yaw_rad, p_radps, q_radps, r_radps) -> None:
    """Keep an attitude reading.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    t_s : float
        Time of the reading, s.
    roll_rad, pitch_rad, yaw_rad : float
        Euler angles of {b} relative to NED, rad.
    p_radps, q_radps, r_radps : float
        Body rates, rad/s.
    """
    F[F_ATT_T], F[F_ROLL], F[F_PITCH], F[F_YAW] = t_s, roll_rad, pitch_rad, yaw_rad
    F[F_P], F[F_Q], F[F_R], F[F_HAVE_ATT] = p_radps, q_radps, r_radps, 1.0


@njit
def front_depth(F, t_s, depth_m) -> None:
    """Keep a depth reading and low-pass its rate (:func:`depth_rate_update`).

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    t_s : float
        Time of the reading, s.
    depth_m : float
        Depth, m (NED, down positive).
    """
    if F[F_HAVE_DEPTH] > 0:
        F[F_DEPTH_RATE] = depth_rate_update(F[F_DEPTH_RATE], F[F_DEPTH], F[F_DEPTH_T], depth_m, t_s)
    F[F_DEPTH_T], F[F_DEPTH], F[F_HAVE_DEPTH] = t_s, depth_m, 1.0


@njit
def front_closest_return(F, ranges_m, valid, cos_beam_angle, p_dvl_x_m) -> None:
    """The second-nearest valid return projected on the boresight, as a distance from the CO: two
    beams must agree that the net is close, so one fish echo does not trigger a back-off.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings; ``F[F_CLOSEST]`` is written (NaN with fewer than two returns).
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity (after sanitising).
    cos_beam_angle : float
        cos of the beam tilt from the boresight.
    p_dvl_x_m : float
        The transducer's position ahead of the CO, m, {b}.
    """
    nearest, second = math.inf, math.inf
    for j in range(4):
        if valid[j] and math.isfinite(ranges_m[j]):
            if ranges_m[j] < nearest:
                nearest, second = ranges_m[j], nearest
            elif ranges_m[j] < second:
                second = ranges_m[j]
    F[F_CLOSEST] = second * cos_beam_angle + p_dvl_x_m if math.isfinite(second) else math.nan


@njit
def front_hits(F, t_s, ranges_m, valid, beam_vectors_d, cos_beam_angle, p_dvl_b_m) -> None:
    """Keep the ping's beam hits in {b}: p_dvl + a_j r_j^d, (6.1), the raw returns the safety floor
    projects on the net normal (:func:`~netpen.brain.safety.nearest_return_m`).

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings; the ``F_HIT_*`` slots and ``F_HITS_T`` are written.
    t_s : float
        The ping's time, s.
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity (after sanitising).
    beam_vectors_d : numpy.ndarray, shape (4, 3)
        Beam directions with unit boresight component, {d} (its axes are {b}'s).
    cos_beam_angle : float
        cos of the beam tilt from the boresight.
    p_dvl_b_m : numpy.ndarray, shape (3,)
        The transducer's position, m, {b}.
    """
    F[F_HITS_T] = t_s
    for j in range(4):
        if valid[j] and math.isfinite(ranges_m[j]):
            a = ranges_m[j] * cos_beam_angle
            F[F_HIT_X + j] = p_dvl_b_m[0] + a * beam_vectors_d[j, 0]
            F[F_HIT_Y + j] = p_dvl_b_m[1] + a * beam_vectors_d[j, 1]
        else:
            F[F_HIT_X + j] = F[F_HIT_Y + j] = math.nan


@njit
def front_lever(F, p_dvl_b_m) -> tuple[float, float, float]:
    """omega x r_dvl: what the DVL sees of the vehicle's rotation, from the last body rates.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings (an attitude must have arrived).
    p_dvl_b_m : tuple of float
        Position of the transducer relative to the CO, m, {b}.

    Returns
    -------
    tuple of float
        Lever-arm velocity of the transducer, m/s, {b}.
    """
    p, q, r = F[F_P], F[F_Q], F[F_R]
    return (
        q * p_dvl_b_m[2] - r * p_dvl_b_m[1],
        r * p_dvl_b_m[0] - p * p_dvl_b_m[2],
        p * p_dvl_b_m[1] - q * p_dvl_b_m[0],
    )


@njit
def front_net_track(F, t_s, vx_mps, vy_mps, vz_mps, p_dvl_b_m) -> None:
    """A fresh bottom-track velocity over the net at the transducer, moved to the CO:
    v_CO = v_dvl - omega x r_dvl.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    t_s : float
        Time of the ping, s.
    vx_mps, vy_mps, vz_mps : float
        Velocity of the transducer over the net, m/s, {b}.
    p_dvl_b_m : tuple of float
        Position of the transducer relative to the CO, m, {b}.
    """
    l0, l1, l2 = front_lever(F, p_dvl_b_m)
    F[F_VX], F[F_VY], F[F_VZ], F[F_VEL_T] = vx_mps - l0, vy_mps - l1, vz_mps - l2, t_s


@njit
def front_water_track(F, water_d_mps, p_dvl_b_m) -> bool:
    """A water-track velocity at the transducer, moved to the CO (v_CO = v_dvl - omega x r_dvl).

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    water_d_mps : numpy.ndarray, shape (3,)
        Velocity of the transducer through the water, m/s, {d} aligned with {b} (NaN: none).
    p_dvl_b_m : tuple of float
        Position of the transducer relative to the CO, m, {b}.

    Returns
    -------
    bool
        Whether the ping had a (finite) water track.
    """
    if not (
        math.isfinite(water_d_mps[0]) and math.isfinite(water_d_mps[1]) and math.isfinite(water_d_mps[2])
    ):
        return False
    l0, l1, l2 = front_lever(F, p_dvl_b_m)
    F[F_WX], F[F_WY], F[F_WZ] = water_d_mps[0] - l0, water_d_mps[1] - l1, water_d_mps[2] - l2
    F[F_HAVE_WATER] = 1.0
    return True


@njit
def front_position(F, north_m, east_m) -> None:
    """A position fix (acoustic positioning): kept as the latest.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    north_m, east_m : float
        The fix, m, NED.
    """
    F[F_NORTH], F[F_EAST], F[F_HAVE_POS] = north_m, east_m, 1.0


@njit
def front_navigation_velocity(F, t_s, vx_mps, vy_mps, vz_mps) -> None:
    """A bottom-locked navigation DVL's velocity: taken when the last velocity is older than half
    of ``VELOCITY_TIMEOUT_S`` (the net track has priority).

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings, written in place.
    t_s : float
        The reading's time, s.
    vx_mps, vy_mps, vz_mps : float
        Velocity over ground at the CO, m/s, body frame {b}.
    """
    if t_s - F[F_VEL_T] > 0.5 * VELOCITY_TIMEOUT_S:
        F[F_VX], F[F_VY], F[F_VZ], F[F_VEL_T] = vx_mps, vy_mps, vz_mps, t_s


@njit
def front_velocity_fresh(F, t_s) -> bool:
    """Whether the velocity over ground is at most ``VELOCITY_TIMEOUT_S`` old.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.
    t_s : float
        Time, s.

    Returns
    -------
    bool
        True when fresh.
    """
    return t_s - F[F_VEL_T] <= VELOCITY_TIMEOUT_S


@njit
def front_velocity_stale(F, t_s, relative) -> bool:
    """No velocity to control on: none over ground for ``VELOCITY_TIMEOUT_S``, and no water
    track when the references are relative to the water.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.
    t_s : float
        Time, s.
    relative : bool
        The velocity references are relative to the water (7.10).

    Returns
    -------
    bool
        True when the surge and sway loops should not trust the velocity.
    """
    return not front_velocity_fresh(F, t_s) and not (relative and F[F_HAVE_WATER] > 0)


@njit
def front_feedback_velocity(F, relative) -> tuple[float, float]:
    """(u, v) the surge and sway loops act on: through the water for relative references.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.
    relative : bool
        Use the water track when there is one.

    Returns
    -------
    u, v : float
        Surge and sway velocity at the CO, m/s, body frame {b}.
    """
    if relative and F[F_HAVE_WATER] > 0:
        return F[F_WX], F[F_WY]
    return F[F_VX], F[F_VY]


@njit
def front_depth_rate(F, t_s) -> float:
    """Depth rate: from the body velocity and attitude when fresh, else the filtered depth
    difference.

    Parameters
    ----------
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.
    t_s : float
        Time, s.

    Returns
    -------
    float
        z_dot, m/s (NED, down positive).
    """
    if front_velocity_fresh(F, t_s):
        R = rotation_from_euler(F[F_ROLL], F[F_PITCH], F[F_YAW])
        return R[2, 0] * F[F_VX] + R[2, 1] * F[F_VY] + R[2, 2] * F[F_VZ]
    return F[F_DEPTH_RATE]


class SensorFrontEnd:
    """The owner of one readings array (``F``, the ``F_*`` slots) and the last position fix.

    Parameters
    ----------
    p_dvl_b_m : numpy.ndarray, shape (3,)
        Position of the forward DVL's transducer relative to the CO, m, body frame {b}, on the
        brain's vehicle.
    """

    def __init__(self, p_dvl_b_m: np.ndarray):
        self.p_dvl_b_m = tuple(float(c) for c in p_dvl_b_m)
        self.reset()

    def reset(self) -> None:
        """Forget every reading: no attitude, depth or position, zero velocity that is stale."""
        self.F = front_state()
        self.position: PositionMessage | None = None

    @property
    def ready(self) -> bool:
        """Attitude and depth have arrived: the brain can control."""
        return self.F[F_HAVE_ATT] > 0 and self.F[F_HAVE_DEPTH] > 0

    @property
    def attitude(self) -> AttitudeMessage | None:
        """The last attitude reading (None before the first)."""
        F = self.F
        if F[F_HAVE_ATT] == 0:
            return None
        return AttitudeMessage(*(float(F[i]) for i in (F_ATT_T, F_ROLL, F_PITCH, F_YAW, F_P, F_Q, F_R)))

    @property
    def depth(self) -> DepthMessage | None:
        """The last depth reading (None before the first)."""
        F = self.F
        return DepthMessage(float(F[F_DEPTH_T]), float(F[F_DEPTH])) if F[F_HAVE_DEPTH] > 0 else None

    @property
    def velocity_b(self) -> np.ndarray:
        """Velocity over ground at the CO, m/s, {b} (zero before the first)."""
        return self.F[F_VX : F_VZ + 1].copy()

    @property
    def water_velocity_b(self) -> np.ndarray | None:
        """Velocity through the water at the CO, m/s, {b}; None before the first water track."""
        return self.F[F_WX : F_WZ + 1].copy() if self.F[F_HAVE_WATER] > 0 else None

    @property
    def depth_rate_mps(self) -> float:
        """The low-passed difference of the depth readings, m/s."""
        return float(self.F[F_DEPTH_RATE])

    def on_attitude(self, msg: AttitudeMessage) -> None:
        """Keep the latest attitude reading (:func:`front_attitude`).

        Parameters
        ----------
        msg : AttitudeMessage
            Euler angles (rad, {b} relative to NED) and body rates p, q, r (rad/s).
        """
        front_attitude(
            self.F, float(msg.t_s), float(msg.roll_rad), float(msg.pitch_rad), float(msg.yaw_rad),
            float(msg.p_radps), float(msg.q_radps), float(msg.r_radps),
        )  # fmt: skip

    def on_depth(self, msg: DepthMessage) -> None:
        """Keep the latest depth and update the depth rate (:func:`front_depth`).

        Parameters
        ----------
        msg : DepthMessage
            Depth, m (NED, down positive), and its time, s.
        """
        front_depth(self.F, float(msg.t_s), float(msg.depth_m))

    def on_position(self, msg: PositionMessage) -> None:
        """Keep the latest position fix.

        Parameters
        ----------
        msg : PositionMessage
            Position reading (e.g. of an acoustic positioning system).
        """
        self.position = msg
        front_position(self.F, float(msg.north_m), float(msg.east_m))

    def on_navigation_dvl(self, msg: VelocityMessage) -> None:
        """A bottom-locked navigation DVL: used when the net track is not fresh (the net track has priority).

        The velocity is taken when the last one is older than half of ``VELOCITY_TIMEOUT_S``.

        Parameters
        ----------
        msg : VelocityMessage
            Velocity over ground at the CO, m/s, body frame {b}.
        """
        vx, vy, vz = (float(c) for c in msg.velocity_b_mps)
        front_navigation_velocity(self.F, float(msg.t_s), vx, vy, vz)

    def velocity_fresh(self, t_s: float) -> bool:
        """Whether the velocity over ground is at most ``VELOCITY_TIMEOUT_S`` old.

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        bool
            True when fresh.
        """
        return bool(front_velocity_fresh(self.F, float(t_s)))
