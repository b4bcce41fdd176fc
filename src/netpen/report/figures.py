"""PNG figures of a run, panel for panel like the thesis's Fig. 10.20, made for an operator.

Maps use the chart convention: east to the right, north up. Depth increases
downward in the 3-D view and on every depth axis.

Time plots shade the mission phases (muted colours for normal work, warm
colours only for backing off, aborting and escaping) and scale their y axes to
the tracking part of the run: the initial approach would otherwise squash the
errors that matter into a flat line. What falls outside is clipped and says so.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.colors import LinearSegmentedColormap, Normalize  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection  # noqa: E402

from netpen.scenario import Scenario  # noqa: E402
from netpen.sim.metrics import commanded_heading_metrics  # noqa: E402
from netpen.world.nets import Net  # noqa: E402

FIGURE_NAMES = ("crosstrack", "heading", "speed", "thrusters", "depth", "track_ne", "track_3d")
TIME_PLOTS = ("crosstrack", "heading", "speed", "thrusters", "depth")

# Phase colours from Paul Tol's colour-blind-safe "light" and "pale" schemes. Normal work is
# cool or neutral and pale, so a run that went to plan looks calm; warm colours are kept for
# the phases an operator must look at (backing off, aborting, escaping, a lost net).
PHASE_COLOURS = {
    "init": "#DDDDDD",
    "wait": "#DDDDDD",
    "dive": "#77AADD",
    "search": "#99DDFF",
    "acquire": "#44BB99",
    "follow": "#CCDDAA",
    "track": "#CCDDAA",
    "hold": "#BBCCEE",
    "step_depth": "#AA99DD",
    "ascend": "#BBBBBB",
    "done": "#DDDDDD",
    "lost": "#FFAABB",
    "back_off": "#EE8866",
    "escape": "#EE3377",
    "abort": "#CC3311",
    "aborted": "#CC3311",
}
ALERT_PHASES = frozenset({"lost", "back_off", "escape", "abort", "aborted"})
OTHER_PHASE_COLOUR = "#E8E8E8"
# the phases whose samples set the y scale of the time plots: the vehicle is tracking then
TRACKING_PHASES = ("follow", "hold", "track")

# Okabe-Ito, for lines: distinguishable with every common colour-vision deficiency
LINE_COLOURS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#000000")

# Diverging crosstrack map centred at 0 with a dark centre: a vehicle on track (the usual
# case) draws a dark line that stays visible on a white background, where the white centre
# of RdBu vanished; orange is closer to the net than desired, blue farther (blue/orange is
# the pair colour-blind readers tell apart best).
CROSSTRACK_CMAP = LinearSegmentedColormap.from_list(
    "netpen_crosstrack", ["#E08214", "#9A5B22", "#333333", "#2F6A9A", "#4393C3"]
)
# three short lines: the label is no longer than the colour bar, so none of it runs off the figure
CROSSTRACK_LABEL = "true crosstrack $y_e^*$ [m]\n$y_e^* = d^* - d_d$\n− closer to the net, + farther"


def phase_colour(phase: str) -> str:
    """The colour of a mission phase in the figures.

    Parameters
    ----------
    phase : str
        Phase name from the log's ``phase`` column.

    Returns
    -------
    str
        A matplotlib colour (pale grey for a phase without its own colour).
    """
    return PHASE_COLOURS.get(phase, OTHER_PHASE_COLOUR)


def phase_segments(t: np.ndarray, phase: np.ndarray) -> list[tuple[str, float, float]]:
    """Contiguous runs of one phase as ``(phase, t_start, t_end)``.

    Parameters
    ----------
    t : numpy.ndarray
        Log times [s].
    phase : numpy.ndarray
        The phase of each log row.

    Returns
    -------
    list of tuple
        One entry per run; a run ends where the next begins (the last at ``t[-1]``).
    """
    t = np.asarray(t, float)
    phase = np.asarray(phase).astype(str)
    if t.size == 0:
        return []
    starts = np.r_[0, np.flatnonzero(phase[1:] != phase[:-1]) + 1]
    ends = np.r_[starts[1:], len(t) - 1]
    return [(str(phase[a]), float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def tracking_mask(cols: dict, settle_s: float = 0.0) -> np.ndarray:
    """Rows where the vehicle tracks the net (or its references) after ``settle_s``.

    Falls back to all rows after ``settle_s``, then to every row, when fewer than 10 are left
    (a run that never reached the net still gets axes).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (this reads ``t_s`` and ``phase``).
    settle_s : float
        Start of scoring, s.

    Returns
    -------
    numpy.ndarray of bool
        One flag per log row.
    """
    t = np.asarray(cols["t_s"], float)
    late = t >= settle_s
    mask = late & np.isin(np.asarray(cols["phase"]).astype(str), TRACKING_PHASES)
    if mask.sum() >= 10:
        return mask
    return late if late.sum() >= 10 else np.ones_like(late)


def robust_limits(series, mask: np.ndarray, lo_pct: float = 0.5, hi_pct: float = 99.5):
    """Y limits that show the tracking samples, not an outlier or the approach.

    The percentile range of the masked samples, padded by 20 %; it grows to the masked
    minimum and maximum when they lie within one more span (a real excursion during
    tracking stays on the plot, a single glitch does not stretch it).

    Parameters
    ----------
    series : sequence of numpy.ndarray
        The curves drawn on one axes.
    mask : numpy.ndarray of bool
        The rows that set the scale.
    lo_pct, hi_pct : float
        Percentiles of the core range.

    Returns
    -------
    tuple of float or None
        ``(low, high)``, or None when no finite sample is masked.
    """
    vals = np.concatenate([np.asarray(y, float)[mask] for y in series]) if series else np.zeros(0)
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return None
    lo, hi = np.percentile(vals, [lo_pct, hi_pct])
    span = max(hi - lo, 1e-3 * max(1.0, abs(lo), abs(hi)), 1e-6)
    vmin, vmax = vals.min(), vals.max()
    lo = vmin if vmin >= lo - span else lo
    hi = vmax if vmax <= hi + span else hi
    pad = 0.08 * max(hi - lo, span)
    return float(lo - pad), float(hi + pad)


def _set_tracking_ylim(ax, cols: dict, series, mask: np.ndarray, unit: str) -> None:
    """Scale ``ax`` to the tracking samples and say what is off scale, and when."""
    lims = robust_limits(series, mask)
    if lims is None:
        return
    lo, hi = lims
    ax.set_ylim(lo, hi)
    t = np.asarray(cols["t_s"], float)
    phase = np.asarray(cols["phase"]).astype(str)
    outside = np.zeros(len(t), bool)
    for y in series:
        y = np.asarray(y, float)
        with np.errstate(invalid="ignore"):
            outside |= (y < lo) | (y > hi)
    if not outside.any():
        return
    ys = np.concatenate([np.asarray(y, float)[outside] for y in series])
    ys = ys[np.isfinite(ys) & ((ys < lo) | (ys > hi))]
    first_tracking = t[mask][0] if mask.any() else t[-1]
    before = outside & (t < first_tracking)
    parts = [f"initial approach (to {t[before].max():.0f} s)"] if before.any() else []
    later = outside & ~before
    tracking = later & mask
    parts += [p.replace("_", " ") for p in dict.fromkeys(phase[later & ~mask])]
    if tracking.any():
        parts.append(f"{int(tracking.sum())} tracking samples")
    ax.text(
        0.01,
        0.97,
        f"off scale (clipped): {', '.join(parts)}; range {ys.min():.3g} to {ys.max():.3g} {unit}",
        transform=ax.transAxes,
        va="top",
        ha="left",
        fontsize=9,
        color="0.2",
        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.7", "alpha": 0.9},
        zorder=5,
    )
    # mark the clipped stretches on the edge they left through
    for edge, sel in (
        (hi, np.any([np.asarray(y, float) > hi for y in series], axis=0)),
        (lo, np.any([np.asarray(y, float) < lo for y in series], axis=0)),
    ):
        if sel.any():
            ax.plot(t[sel], np.full(int(sel.sum()), edge), "|", ms=4, color="0.35", clip_on=False, zorder=4)


def _shade_phases(ax, t: np.ndarray, phase: np.ndarray) -> None:
    """Shade each phase's time span, hatching the warm (alert) ones so colour is not the only cue."""
    phase = np.asarray(phase).astype(str)
    trans = ax.get_xaxis_transform()
    for p in dict.fromkeys(phase):
        on = phase == p
        # extend each run to the next sample so adjacent runs meet without gaps
        on = on | np.r_[False, on[:-1]]
        ax.fill_between(
            t,
            0,
            1,
            where=on,
            transform=trans,
            color=phase_colour(p),
            alpha=0.45 if p in ALERT_PHASES else 0.35,
            hatch="///" if p in ALERT_PHASES else None,
            lw=0,
            zorder=0,
        )


def _phase_legend(fig, phase: np.ndarray) -> None:
    present = list(dict.fromkeys(np.asarray(phase).astype(str)))
    handles = [
        Patch(
            facecolor=phase_colour(p),
            alpha=0.6,
            hatch="///" if p in ALERT_PHASES else None,
            edgecolor="0.5",
            label=p.replace("_", " "),
        )
        for p in present
    ]
    fig.legend(
        handles=handles,
        loc="outside lower center",
        ncol=min(len(handles), 8),
        fontsize=10,
        title="phase (shading)",
        title_fontsize=10,
        frameon=False,
    )


def _time_axes(nrows: int, height: float, cols: dict):
    fig, axes = plt.subplots(
        nrows, 1, figsize=(8.4, height), sharex=True, layout="constrained", squeeze=False
    )
    axes = axes[:, 0]
    for ax in axes:
        _shade_phases(ax, cols["t_s"], cols["phase"])
        ax.grid(alpha=0.3)
        ax.margins(x=0)
    axes[-1].set_xlabel("time [s]")
    _phase_legend(fig, cols["phase"])
    return fig, axes


def _line_legend(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False, borderaxespad=0)


def _unwrap_deg(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    out = np.full_like(a, np.nan)
    ok = np.isfinite(a)
    out[ok] = np.degrees(np.unwrap(a[ok]))
    return out


def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(np.sin(a), np.cos(a)))


def band_depths(cols: dict) -> list[float]:
    """The depth of each mission band, as the depth reference while following it.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``mission_band``, ``depth_d_m``, ``phase``).

    Returns
    -------
    list of float
        One depth per band reached, in band order; empty without a mission.
    """
    band = np.asarray(cols.get("mission_band", np.zeros(0)), float)
    depth_d = np.asarray(cols.get("depth_d_m", np.zeros(0)), float)
    if band.size == 0 or not np.isfinite(band).any():
        return []
    follow = np.asarray(cols["phase"]).astype(str) == "follow"
    out = []
    for b in np.unique(band[np.isfinite(band) & (band > 0)]):
        sel = (band == b) & follow & np.isfinite(depth_d)
        if sel.any():
            out.append(float(np.median(depth_d[sel])))
    return out


FIGURE_DPI = 100

# fonts sized for a figure shown at about its own width, side by side in report.html
STYLE = {"font.size": 11, "axes.titlesize": 12, "axes.labelsize": 11, "legend.fontsize": 10}


def write_figures(cols: dict, net: Net, s: Scenario, out_dir: str | Path) -> list[Path]:
    """Write the run's figures into ``out_dir``.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns.
    net : Net
        The world's net (outline for the track plots).
    s : Scenario
        The scenario that ran (settling time).
    out_dir : str or Path
        Where the PNGs go.

    Returns
    -------
    list of Path
        The files written, named as in ``FIGURE_NAMES``.
    """
    out = Path(out_dir)
    paths = []
    with plt.rc_context(STYLE):
        for name, fig in make_figures(cols, net, s).items():
            paths.append(out / f"{name}.png")
            fig.savefig(paths[-1], dpi=FIGURE_DPI)
            plt.close(fig)
    return paths


def make_figures(cols: dict, net: Net, s: Scenario) -> dict:
    """The run's figures as matplotlib figures, not yet saved (the caller closes them).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns.
    net : Net
        The world's net (outline for the track plots).
    s : Scenario
        The scenario that ran (settling time).

    Returns
    -------
    dict of str to matplotlib.figure.Figure
        One figure per name of ``FIGURE_NAMES``, in that order.
    """
    with plt.rc_context(STYLE):
        return _make_figures(cols, net, s)


def _make_figures(cols: dict, net: Net, s: Scenario) -> dict:
    t = np.asarray(cols["t_s"], float)
    figs: dict = {}
    mask = tracking_mask(cols, s.metrics.settle_s)
    c0, c1, c2 = LINE_COLOURS[0], LINE_COLOURS[1], LINE_COLOURS[6]

    # (a) crosstrack error, true and estimated
    fig, (ax,) = _time_axes(1, 4.0, cols)
    # the estimate first, so the true error (what the metrics score) is drawn on top
    ax.plot(t, cols["ye_est_m"], "--", color=c1, lw=0.9, label=r"estimated $y_e = d - d_d$")
    ax.plot(t, cols["ye_true_m"], color=c0, lw=1.0, label=r"true $y_e^* = d^* - d_d$")
    ax.axhline(0, color="k", lw=0.6)
    ax.set(
        ylabel="crosstrack error [m]\n(+ farther from the net)",
        title="Crosstrack error (y scaled to the tracking phases)",
    )
    _set_tracking_ylim(ax, cols, [cols["ye_true_m"], cols["ye_est_m"]], mask, "m")
    _line_legend(ax)
    figs["crosstrack"] = fig

    # (b) heading: psi, psi_d and psi* over the run, and the errors that matter
    fig, axes = _time_axes(2, 5.6, cols)
    axes[0].plot(t, _unwrap_deg(cols["yaw_rad"]), color=c0, lw=1.0, label=r"$\psi$")
    axes[0].plot(t, _unwrap_deg(cols["psi_d_rad"]), "--", color=c1, lw=1.0, label=r"$\psi_d$ (from the DVL)")
    axes[0].plot(t, _unwrap_deg(cols["psi_true_rad"]), ":", color=c2, lw=1.0, label=r"$\psi^*$ (true normal)")
    axes[0].set(ylabel="heading [deg, clockwise\nfrom north, unwrapped]", title="Heading")
    yaw, psi_d = np.asarray(cols["yaw_rad"], float), np.asarray(cols["psi_d_rad"], float)
    psi_true = np.asarray(cols["psi_true_rad"], float)
    # the error against the commanded heading is the tracking error; against the true normal it
    # also holds the deliberate bow offset (guidance.look_ahead_yaw_deg), drawn apart so a 10 deg
    # offset does not read as a 10 deg error
    err_cmd = _wrap_deg(yaw - psi_d)
    err = _wrap_deg(yaw - psi_true)
    # the DVL's estimate of the net normal against the true one: psi_n_est is psi_d less the
    # offset, which is no estimation error
    normal = np.asarray(cols.get("psi_n_est_rad", psi_d), float)
    err_d = _wrap_deg(normal - psi_true)
    offset = _wrap_deg(psi_d - normal)
    axes[1].plot(t, err, color=c2, lw=0.6, alpha=0.5, label=r"$\psi - \psi^*$ (vs true normal)")
    axes[1].plot(t, err_d, "--", color=c1, lw=0.9, label=r"$\hat\psi_n - \psi^*$ (normal estimate)")
    axes[1].plot(t, err_cmd, color=c0, lw=0.9, label=r"$\psi - \psi_d$ (vs commanded)")
    size = commanded_heading_metrics(cols, mask)["heading_offset_commanded_deg"]
    if np.isfinite(size) and size >= 0.05:
        axes[1].plot(t, offset, ":", color="k", lw=1.4, label=f"commanded offset {size:.0f}°")
    axes[1].axhline(0, color="k", lw=0.6)
    axes[1].set(ylabel="heading error\n[deg, + clockwise]")
    _set_tracking_ylim(axes[1], cols, [err_cmd, err, err_d], mask, "deg")
    for ax in axes:
        _line_legend(ax)
    figs["heading"] = fig

    # (c) speed: U vs U_d, and the surge/sway references
    fig, axes = _time_axes(3, 6.8, cols)
    U = np.hypot(cols["u_mps"], cols["v_mps"])
    U_d = np.hypot(cols["u_d_mps"], cols["v_d_mps"])
    for ax, (y, yd, lab, name) in zip(
        axes,
        (
            (U, U_d, "speed [m/s]", "U"),
            (cols["u_mps"], cols["u_d_mps"], "surge [m/s,\n+ forward]", "u"),
            (cols["v_mps"], cols["v_d_mps"], "sway [m/s,\n+ starboard]", "v"),
        ),
        strict=True,
    ):
        ax.plot(t, y, color=c0, lw=0.9, label=f"${name}$")
        ax.plot(t, yd, "--", color=c1, lw=0.9, label=f"${name}_d$")
        ax.set(ylabel=lab)
        _set_tracking_ylim(ax, cols, [y, yd], mask, "m/s")
        _line_legend(ax)
    axes[0].set_title("Speed over ground")
    figs["speed"] = fig

    # (d) thruster forces and the generalized force they make
    fig, axes = _time_axes(2, 6.2, cols)
    thrusts = []
    for i in range(1, 7):
        key = f"thrust_{i}_n"
        if key in cols:
            axes[0].plot(t, cols[key], lw=0.7, color=LINE_COLOURS[i - 1], label=f"thruster {i}")
            thrusts.append(cols[key])
    axes[0].set(ylabel="thrust [N, + forward\nalong the thruster]", title="Thruster forces")
    _set_tracking_ylim(axes[0], cols, thrusts, mask, "N")
    taus = []
    for j, (key, lab) in enumerate(
        (
            ("tau_x_n", "X [N, + forward]"),
            ("tau_y_n", "Y [N, + starboard]"),
            ("tau_z_n", "Z [N, + down]"),
            ("tau_n_nm", "N [N m, + clockwise]"),
        )
    ):
        axes[1].plot(t, cols[key], lw=0.7, color=LINE_COLOURS[j], label=lab)
        taus.append(cols[key])
    axes[1].set(ylabel="generalized force\n[N, N m] in {b}")
    _set_tracking_ylim(axes[1], cols, taus, mask, "N")
    for ax in axes:
        _line_legend(ax)
    figs["thrusters"] = fig

    # (e) depth and its error; depth grows downward like in the water
    fig, axes = _time_axes(2, 5.6, cols)
    down, depth_d = (
        np.asarray(cols["down_m"], float),
        np.asarray(cols.get("depth_d_m", cols["down_m"]), float),
    )
    axes[0].plot(t, down, color=c0, lw=1.0, label="depth")
    axes[0].plot(t, depth_d, "--", color=c1, lw=1.0, label="depth reference")
    for k, z in enumerate(band_depths(cols), start=1):
        axes[0].axhline(z, color="0.45", lw=0.7, ls=":")
        axes[0].annotate(
            f"band {k}: {z:.1f} m",
            (1.0, z),
            xycoords=("axes fraction", "data"),
            xytext=(4, 0),
            textcoords="offset points",
            va="center",
            fontsize=9,
            color="0.3",
        )
    top = float(np.nanmax(np.r_[down, depth_d])) if np.isfinite(down).any() else 1.0
    axes[0].set_ylim(top + 0.05 * max(top, 1.0) + 0.2, min(0.0, float(np.nanmin(down))))
    axes[0].set(ylabel="depth [m]\n(down +, drawn down)", title="Depth")
    dz = down - depth_d
    axes[1].plot(t, dz, color=c0, lw=0.9, label="depth − reference")
    axes[1].axhline(0, color="k", lw=0.6)
    # positive = too deep, drawn below like the depth above it; the label says so, because
    # an error axis growing downward is not what a reader expects
    axes[1].set(ylabel="depth error [m]\n(down +, too deep)")
    _set_tracking_ylim(axes[1], cols, [dz], mask, "m")
    axes[1].invert_yaxis()
    axes[0].legend(loc="lower left", framealpha=0.9)  # the right margin holds the band labels
    _line_legend(axes[1])
    figs["depth"] = fig

    # (f) north-east track over the net outline, coloured by the true crosstrack error
    ye = np.asarray(cols["ye_true_m"], float)
    norm, extend = crosstrack_norm(ye, mask)
    fig, ax = plt.subplots(figsize=(7.4, 6.4), layout="constrained")
    outline = _outline_for_plot(net, cols)
    ax.plot(outline[:, 1], outline[:, 0], color="0.6", lw=2.5, label="net", zorder=1)
    step = max(1, len(t) // 8000)
    e, n = np.asarray(cols["east_m"])[::step], np.asarray(cols["north_m"])[::step]
    seg = np.stack([np.column_stack([e[:-1], n[:-1]]), np.column_stack([e[1:], n[1:]])], axis=1)
    lc = LineCollection(seg, cmap=CROSSTRACK_CMAP, norm=norm, lw=1.6, zorder=2)
    lc.set_array(np.nan_to_num(ye[::step][:-1]))
    ax.add_collection(lc)
    ax.plot(e[0], n[0], "o", ms=8, mfc="white", mec="black", label="start", zorder=3)
    ax.plot(e[-1], n[-1], "s", ms=8, mfc="black", mec="black", label="end", zorder=3)
    ax.set(xlabel="east [m]", ylabel="north [m]", title="Track in the north-east plane")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.legend(loc="upper right", framealpha=0.9)
    ax.grid(alpha=0.3)
    fig.colorbar(lc, ax=ax, extend=extend, shrink=0.8, label=CROSSTRACK_LABEL)
    figs["track_ne"] = fig

    # (g) 3-D track, same colours
    fig = plt.figure(figsize=(7.4, 6.4), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    depth_bottom = net.wall_depth_m if np.isfinite(net.wall_depth_m) else float(np.nanmax(cols["down_m"]) + 3)
    for z in (0.0, depth_bottom):
        ax.plot(outline[:, 1], outline[:, 0], np.full(len(outline), z), color="0.6", lw=1)
    for p in outline[:: max(1, len(outline) // 16)]:
        ax.plot([p[1], p[1]], [p[0], p[0]], [0, depth_bottom], color="0.8", lw=0.6)
    step3 = max(1, len(t) // 4000)
    pts = np.column_stack([cols["east_m"], cols["north_m"], cols["down_m"]])[::step3]
    lc3 = Line3DCollection(np.stack([pts[:-1], pts[1:]], axis=1), cmap=CROSSTRACK_CMAP, norm=norm, lw=1.4)
    lc3.set_array(np.nan_to_num(ye[::step3][:-1]))
    ax.add_collection3d(lc3)
    ax.set(xlabel="east [m]", ylabel="north [m]", zlabel="depth [m, down]", title="Track in 3-D")
    ax.invert_zaxis()
    fig.colorbar(lc3, ax=ax, extend=extend, shrink=0.6, pad=0.08, label=CROSSTRACK_LABEL)
    figs["track_3d"] = fig
    return figs


def crosstrack_norm(ye: np.ndarray, mask: np.ndarray) -> tuple[Normalize, str]:
    """Colour limits of the crosstrack map: symmetric about 0, covering the measured range.

    The limit is the largest |y_e*| while tracking, so every tracking sample has its own
    colour; the approach, if farther, is drawn in the end colour and the colour bar says so
    with an arrow.

    Parameters
    ----------
    ye : numpy.ndarray
        True crosstrack error [m].
    mask : numpy.ndarray of bool
        The tracking rows.

    Returns
    -------
    tuple
        The ``Normalize`` and the colour bar's ``extend`` ("neither", "min", "max", "both").
    """
    ye = np.asarray(ye, float)
    vals = ye[mask & np.isfinite(ye)]
    if vals.size == 0:
        vals = ye[np.isfinite(ye)]
    c = float(np.max(np.abs(vals))) if vals.size else 1.0
    c = max(c, 0.01)
    finite = ye[np.isfinite(ye)]
    low, high = bool((finite < -c).any()), bool((finite > c).any())
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max", (True, True): "both"}[
        (low, high)
    ]
    return Normalize(-c, c), extend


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
