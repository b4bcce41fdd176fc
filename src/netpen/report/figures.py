"""PNG figures of a net-following run, panel for panel like the thesis's Fig. 10.20.

Maps use the chart convention: east to the right, north up. Depth increases
downward in the 3-D view.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from netpen.scenario import Scenario  # noqa: E402
from netpen.world.nets import Net  # noqa: E402

FIGURE_NAMES = ("crosstrack", "heading", "speed", "thrusters", "track_ne", "track_3d")


def _unwrap_deg(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    out = np.full_like(a, np.nan)
    ok = np.isfinite(a)
    out[ok] = np.degrees(np.unwrap(a[ok]))
    return out


def _shade_settle(ax, s: Scenario) -> None:
    if s.metrics.settle_s > 0:
        ax.axvspan(0, s.metrics.settle_s, color="0.92", zorder=0, label="settling (not scored)")


def write_figures(cols: dict, net: Net, s: Scenario, out_dir: str | Path) -> list[Path]:
    """Write the run's figures into ``out_dir``; returns the paths."""
    out = Path(out_dir)
    t = cols["t_s"]
    paths = []

    def save(fig, name):
        p = out / f"{name}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    # (a) crosstrack error, true and estimated
    fig, ax = plt.subplots(figsize=(9, 3.6))
    _shade_settle(ax, s)
    ax.plot(t, cols["ye_true_m"], label=r"true $y_e^* = d^* - d_d$")
    ax.plot(t, cols["ye_est_m"], "--", label=r"estimated $y_e = d - d_d$ (plane fit)")
    ax.axhline(0, color="k", lw=0.6)
    ax.set(xlabel="time [s]", ylabel="crosstrack error [m]", title="Crosstrack error")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    save(fig, "crosstrack")

    # (b) heading: psi, psi_d and psi*
    fig, ax = plt.subplots(figsize=(9, 3.6))
    ax.plot(t, _unwrap_deg(cols["yaw_rad"]), label=r"$\psi$")
    ax.plot(t, _unwrap_deg(cols["psi_d_rad"]), "--", label=r"$\psi_d$ (net normal from DVL)")
    ax.plot(t, _unwrap_deg(cols["psi_true_rad"]), ":", label=r"$\psi^*$ (true)")
    ax.set(xlabel="time [s]", ylabel="heading [deg, unwrapped]", title="Heading tracking")
    ax.legend()
    ax.grid(alpha=0.3)
    save(fig, "heading")

    # (c) speed: U vs U_d, and the surge/sway references
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    U = np.hypot(cols["u_mps"], cols["v_mps"])
    U_d = np.hypot(cols["u_d_mps"], cols["v_d_mps"])
    axes[0].plot(t, U, label="U")
    axes[0].plot(t, U_d, "--", label=r"$U_d$")
    axes[0].set(ylabel="speed [m/s]", title="Speed over ground")
    axes[1].plot(t, cols["u_mps"], label="u")
    axes[1].plot(t, cols["u_d_mps"], "--", label=r"$u_d$")
    axes[1].set(ylabel="surge [m/s]")
    axes[2].plot(t, cols["v_mps"], label="v")
    axes[2].plot(t, cols["v_d_mps"], "--", label=r"$v_d$")
    axes[2].set(ylabel="sway [m/s]", xlabel="time [s]")
    for ax in axes:
        ax.legend(loc="upper right")
        ax.grid(alpha=0.3)
    save(fig, "speed")

    # (d) thruster forces and the generalized force they make
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i in range(1, 7):
        key = f"thrust_{i}_n"
        if key in cols:
            axes[0].plot(t, cols[key], lw=0.9, label=f"thruster {i}")
    axes[0].set(ylabel="thrust [N]", title="Thruster forces")
    axes[0].legend(ncol=3, fontsize=8, loc="upper right")
    for key, lab in (
        ("tau_x_n", "X [N]"),
        ("tau_y_n", "Y [N]"),
        ("tau_z_n", "Z [N]"),
        ("tau_n_nm", "N [N m]"),
    ):
        axes[1].plot(t, cols[key], lw=0.9, label=lab)
    axes[1].set(ylabel="generalized force", xlabel="time [s]")
    axes[1].legend(ncol=4, fontsize=8, loc="upper right")
    for ax in axes:
        ax.grid(alpha=0.3)
    save(fig, "thrusters")

    # (e) north-east track over the net outline
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    outline = _outline_for_plot(net, cols)
    ax.plot(outline[:, 1], outline[:, 0], color="0.3", lw=2, label="net")
    ax.plot(cols["east_m"], cols["north_m"], color="C0", lw=1.2, label="ROV track")
    ax.plot(cols["east_m"][0], cols["north_m"][0], "go", label="start")
    ax.plot(cols["east_m"][-1], cols["north_m"][-1], "rs", label="end")
    ax.set(xlabel="east [m]", ylabel="north [m]", title="Track in the north-east plane")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    save(fig, "track_ne")

    # (f) 3-D track
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    depth_bottom = net.wall_depth_m if np.isfinite(net.wall_depth_m) else float(np.nanmax(cols["down_m"]) + 3)
    for z in (0.0, depth_bottom):
        ax.plot(outline[:, 1], outline[:, 0], np.full(len(outline), z), color="0.5", lw=1)
    for p in outline[:: max(1, len(outline) // 16)]:
        ax.plot([p[1], p[1]], [p[0], p[0]], [0, depth_bottom], color="0.75", lw=0.6)
    ax.plot(cols["east_m"], cols["north_m"], cols["down_m"], color="C0", lw=1.2)
    ax.set(xlabel="east [m]", ylabel="north [m]", zlabel="depth [m]", title="Track in 3-D")
    ax.invert_zaxis()
    save(fig, "track_3d")
    return paths


def _outline_for_plot(net: Net, cols: dict) -> np.ndarray:
    """The net outline; an open wall is clipped to the neighbourhood of the track."""
    pts = net.outline.sample()
    if net.outline.closed:
        return pts
    n, e = cols["north_m"], cols["east_m"]
    a, b = pts[0], pts[-1]
    tangent = (b - a) / np.linalg.norm(b - a)
    proj = (np.column_stack([n, e]) - a) @ tangent
    lo, hi = proj.min() - 5.0, proj.max() + 5.0
    return np.array([a + lo * tangent, a + hi * tangent])
