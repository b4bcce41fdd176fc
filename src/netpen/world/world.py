"""The world as one object: plant state, environment, net and sensors.

The world owns and integrates its state; the runner asks it to advance and to
sample sensors. Truth (the state, the thrust, the net's closest point) is read
by the runner for the log and the metrics only; the brain gets sensor messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from netpen.messages import (
    AttitudeMessage,
    CameraImage,
    DepthMessage,
    DvlMessage,
    PositionMessage,
    ThrusterStatusMessage,
    VelocityMessage,
)
from netpen.vehicle_config import VehicleConfig
from netpen.world.camera import NetCamera
from netpen.world.contact import contact_params, hull_contact
from netpen.world.current import ConstantCurrent
from netpen.world.damage import NetDamage
from netpen.world.dynamics import (
    EnvParams,
    new_contact_gate,
    new_wave_anchor,
    rk4_advance,
    thrust_from_spin,
    water_motion,
)
from netpen.world.nets import Net
from netpen.world.sensors import AttitudeSensor, DepthSensor, DvlSensor, NavigationDvl, PositionSensor
from netpen.world.vehicle import plant_params_from_config
from netpen.world.waves import WaveComponents


@dataclass(frozen=True)
class WorldFaults:
    """Faults of the vehicle and its environment (the DVL's are the sensor's own, :class:`DvlFaults`).

    Parameters
    ----------
    thruster_failed : int, optional
        0-based thruster (vehicle file order) that stops producing thrust; None for none.
    thruster_failed_from_s : float
        When it fails, simulation time, s.
    current_step_at_s : float, optional
        When the current switches at once to ``current_step``, s.
    current_step : ConstantCurrent, optional
        The current after the step.
    """

    thruster_failed: int | None = None  # 0-based thruster that stops producing thrust
    thruster_failed_from_s: float = 0.0
    current_step_at_s: float | None = None  # the current switches at once to current_step
    current_step: ConstantCurrent | None = None

    @cached_property
    def current_step_kernel(self) -> tuple[float, np.ndarray]:
        """The current step for compiled code: (time or NaN for none, s; the current after it in {n}, m/s).

        It takes effect at the first command at or after that time (:meth:`World.command`).
        """
        if self.current_step_at_s is None or self.current_step is None:
            return math.nan, np.zeros(3)
        return float(self.current_step_at_s), self.current_step.velocity_ned()


@dataclass
class World:
    """The world: plant state, environment, net and sensors; it owns and integrates its state.

    The runner asks it to advance and to sample sensors; its truth (state, thrust, water
    velocity) is for the log and the metrics only.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle as simulated (the truth, already scaled by any model error).
    net : Net or MeshNet
        The net.
    current : ConstantCurrent
        The current.
    dvl : DvlSensor
        The forward-looking DVL.
    depth_sensor : DepthSensor
        The pressure depth sensor.
    attitude_sensor : AttitudeSensor
        The AHRS.
    eta0 : numpy.ndarray, shape (6,)
        Initial pose [x, y, z, phi, theta, psi] in {n}, m and rad.
    nu0 : numpy.ndarray, shape (6,)
        Initial body velocity in {b}, m/s and rad/s.
    waves : WaveComponents
        The sea state (calm by default).
    nav_dvl : NavigationDvl, optional
        A down-looking navigation DVL, if fitted.
    positioning : PositionSensor, optional
        Acoustic positioning, if fitted.
    faults : WorldFaults
        Vehicle and environment faults.
    camera : NetCamera, optional
        The inspection camera, if images are rendered (an analytic net only).
    damage : NetDamage, optional
        Holes and distractors on the net (what the camera sees).
    camera_rng : numpy.random.Generator, optional
        For the camera's fish and sensor noise.
    """

    vehicle: VehicleConfig
    net: Net
    current: ConstantCurrent
    dvl: DvlSensor
    depth_sensor: DepthSensor
    attitude_sensor: AttitudeSensor
    eta0: np.ndarray
    nu0: np.ndarray = field(default_factory=lambda: np.zeros(6))
    waves: WaveComponents = field(default_factory=WaveComponents.calm)
    nav_dvl: NavigationDvl | None = None
    positioning: PositionSensor | None = None
    faults: WorldFaults = field(default_factory=WorldFaults)
    camera: NetCamera | None = None
    damage: NetDamage | None = None
    camera_rng: np.random.Generator | None = None

    def __post_init__(self):
        self.params = plant_params_from_config(self.vehicle)
        n_thr = self.vehicle.thrusters.count
        self.x = np.concatenate([np.asarray(self.eta0, float), np.asarray(self.nu0, float), np.zeros(n_thr)])
        self._n_cmd = np.zeros(n_thr)
        w = self.waves
        self.env = EnvParams(
            self.current.velocity_ned(),
            w.omega_radps,
            w.amplitude_m,
            w.wavenumber_radpm,
            w.phase_rad,
            w.direction_ne,
            *new_wave_anchor(w.omega_radps.size),
            self.net.kernel,
            contact_params(float(self.vehicle.M[0, 0])),
            new_contact_gate(),
        )
        self.t_s = 0.0

    # -- actuation and time --------------------------------------------------------------
    def command(self, normalized: np.ndarray) -> None:
        """Apply thruster commands; like an ESC, the world clips them to [-1, 1].

        Also where a scheduled thruster failure zeroes its command and a current step takes
        effect (both checked at the world's current time).

        Parameters
        ----------
        normalized : numpy.ndarray, shape (n_thrusters,)
            Normalised commands, vehicle file order; held until the next call.
        """
        self._n_cmd = np.clip(np.asarray(normalized, float), -1.0, 1.0)
        f = self.faults
        if f.thruster_failed is not None and self.t_s >= f.thruster_failed_from_s:
            self._n_cmd[f.thruster_failed] = 0.0
        step_at_s, current_after_n = f.current_step_kernel
        if self.t_s >= step_at_s:  # False for NaN: no step
            self.env = self.env._replace(current_n=current_after_n)

    def warm_up(self) -> None:
        """Load (or compile) the plant kernels without touching the state."""
        rk4_advance(self.x, self.t_s, self._n_cmd, self.env, 1e-3, 1, self.params)

    def advance(self, dt_s: float, steps: int) -> None:
        """Integrate the plant by ``steps`` RK4 steps of ``dt_s`` with the held command.

        Parameters
        ----------
        dt_s : float
            Physics step, s.
        steps : int
            Number of steps (nothing happens for 0).
        """
        if steps > 0:
            self.x = rk4_advance(self.x, self.t_s, self._n_cmd, self.env, dt_s, steps, self.params)
            self.t_s += steps * dt_s

    def water_velocity_ned(self) -> np.ndarray:
        """Current plus wave orbital velocity at the vehicle (truth).

        Returns
        -------
        numpy.ndarray, shape (3,)
            Water velocity in {n}, m/s.
        """
        return water_motion(self.x[0:3], self.t_s, self.env)[0]

    # -- sensing ------------------------------------------------------------------------
    def sample_dvl(self, t_s: float) -> DvlMessage:
        """A ping of the forward-looking DVL now.

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        DvlMessage
            The ping.
        """
        return self.dvl.measure(t_s, self.eta, self.nu, self.net, self.water_velocity_ned())

    def sample_thruster_status(self, t_s: float) -> ThrusterStatusMessage:
        """ESC telemetry: every thruster ok except a failed one (once its failure time is reached).

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        ThrusterStatusMessage
            Which thrusters work.
        """
        ok = np.ones(self.vehicle.thrusters.count, bool)
        f = self.faults
        if f.thruster_failed is not None and t_s >= f.thruster_failed_from_s:
            ok[f.thruster_failed] = False
        return ThrusterStatusMessage(t_s, ok)

    def sample_nav_dvl(self, t_s: float) -> VelocityMessage:
        """A reading of the navigation DVL (requires ``nav_dvl``).

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        VelocityMessage
            Body velocity over ground in {b}, m/s.
        """
        return self.nav_dvl.measure(t_s, self.nu)

    def sample_position(self, t_s: float) -> PositionMessage:
        """A fix of the acoustic positioning (requires ``positioning``).

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        PositionMessage
            Horizontal position in {n}, m.
        """
        return self.positioning.measure(t_s, self.eta)

    def sample_depth(self, t_s: float) -> DepthMessage:
        """A depth reading.

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        DepthMessage
            Depth, m.
        """
        return self.depth_sensor.measure(t_s, self.eta)

    def sample_attitude(self, t_s: float) -> AttitudeMessage:
        """An AHRS reading.

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        AttitudeMessage
            Euler angles (rad) and body rates (rad/s).
        """
        return self.attitude_sensor.measure(t_s, self.eta, self.nu)

    def sample_camera(self, t_s: float) -> CameraImage:
        """A camera frame rendered from the true pose, velocity (motion blur), net and damage.

        Parameters
        ----------
        t_s : float
            Timestamp of the message, s.

        Returns
        -------
        CameraImage
            The grayscale image.

        Raises
        ------
        RuntimeError
            When the world has no camera.
        """
        if self.camera is None:
            raise RuntimeError("this world has no camera ([camera] images off)")
        img = self.camera.render(self.eta, self.nu, self.net, self.damage, t_s, self.camera_rng)
        return CameraImage(t_s, img)

    # -- truth (for logs and metrics only) -------------------------------------------------
    @property
    def eta(self) -> np.ndarray:
        """True pose [x, y, z, phi, theta, psi] in {n}, m and rad (a copy, shape (6,))."""
        return self.x[0:6].copy()

    @property
    def nu(self) -> np.ndarray:
        """True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s (a copy, shape (6,))."""
        return self.x[6:12].copy()

    def contact(self) -> tuple[float, float, np.ndarray]:
        """The net's contact on the hull now (truth, :mod:`netpen.world.contact`).

        Returns
        -------
        force_n : float
            Magnitude of the contact force, N (0 when clear).
        penetration_m : float
            How far the hull box is into the net, m (<= 0 when clear).
        point_ned_m : numpy.ndarray, shape (3,)
            The hull's point nearest the net in {n}, m.
        """
        _, force, pen, c0, c1, c2 = hull_contact(
            self.x[0:6], self.x[6:12], self.params.hull_half_m, self.env.net, self.env.contact, np.empty(6)
        )
        return force, pen, np.array([c0, c1, c2])

    def thrust_n(self) -> np.ndarray:
        """True thrust of each thruster from its spin state (truth).

        Returns
        -------
        numpy.ndarray, shape (n_thrusters,)
            Thrust along each thruster's direction, N.
        """
        p = self.params
        return thrust_from_spin(self.x[12:], p.thrust_forward_n, p.thrust_reverse_n)
