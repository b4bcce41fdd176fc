"""What the brain reports every tick: its telemetry (declared once, here) and its output.

Every key is a float column of the run log (NaN when it does not apply this tick),
except ``TELEMETRY_STRING_KEYS``. The runner writes them, the compiled engine fills
the same keys, the metrics and the report read them by these names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from netpen.brain.control import DOFS
from netpen.messages import ThrusterCommand

TELEMETRY_STRING_KEYS = ("phase", "nav_status")
TELEMETRY_KEYS = (
    "d_est_m",  # the estimated distance guidance used (m)
    "ye_est_m",  # d_est - d_d (m)
    "psi_d_rad",  # heading reference
    "psi_n_est_rad",  # psi_d less the heading offset: the net normal the vehicle follows (net phases)
    "u_d_mps",  # surge and sway references (through the water with relative velocities)
    "v_d_mps",
    "depth_d_m",
    "u_est_mps",  # velocity over ground at the CO, {b}
    "v_est_mps",
    "ur_est_mps",  # velocity through the water (water track), {b}
    "vr_est_mps",
    "beams_used",
    "estimate_age_s",  # time since the estimate's fit
    "tau_cmd_x_n",  # the controllers' demand [X, Y, Z, N]
    "tau_cmd_y_n",
    "tau_cmd_z_n",
    "tau_cmd_n_nm",
    "horizontal_scale",  # the allocation's scale of the horizontal demand (< 1: saturated)
    "speed_scale",  # the thrust-limited speed governor's U_d scale
    "supervisor_gamma",  # Gamma of (7.14)
    "y_int_m",  # the integral state of (7.10)
    "ye_path_m",  # path following: crosstrack to the path
    "velocity_stale",  # 1 when the surge and sway loops had no velocity to act on
    "d_fit_m",  # the thesis's raw single-ping fit, for comparison
    "nav_time_since_fit_s",
    "nav_rejected_beams",
    "mission_band",  # 1-based depth band of the inspection
    "psi_f_rad",  # the future plane's heading (6.13)
    "ye_ff_m",  # the feedforward crosstrack (7.12), rho = 1 m (Fig. 10.1)
    "ye_curved_m",  # the curved-path crosstrack (6.20)
    "north_est_m",  # path following: acoustic position
    "east_est_m",
    "tau_ff_x_n",  # the current (and wave) feedforward in the surge and sway demand
    "tau_ff_y_n",
    "d_margin_m",  # the adaptive safety margin on d_d (guidance keeps d_d + this)
    "wave_period_s",  # the period the wave filter is tuned to (NaN: passing through)
    "safety_active",  # 1: the floor changed the demand or required a push (netpen.brain.safety; NaN: no net)
    "safety_margin_m",  # its barrier h_s (S.1): distance beyond the floor less the stopping distance
    "safety_force_n",  # the force it moved away from the net along the normal (N)
    "safety_closing_mps",  # the closing speed toward the net it used
    "safety_onto_net_mps",  # the estimated current onto the net
    "safety_limit_mps",  # the current onto the net it holds: away thrust vs damping, squared up to the net
    "safety_pinned_s",  # how long inside its barrier at full thrust without opening it (0: not; NaN: no net)
    "safety_normal_rad",  # the net normal's heading toward the net
    *(f"s_{d}" for d in DOFS),  # sliding variables
    *(f"alpha_{d}" for d in DOFS),  # super-twisting gains
)


@dataclass(frozen=True)
class BrainOutput:
    """One tick of the brain: the thruster command, the telemetry (``TELEMETRY_KEYS`` and
    ``TELEMETRY_STRING_KEYS``), the mission events since the last tick, and whether the
    task is over (the mission done or aborted at the surface)."""

    command: ThrusterCommand
    telemetry: dict[str, float | str]
    events: tuple = field(default_factory=tuple)  # netpen.brain.mission_events.MissionEvent
    done: bool = False
