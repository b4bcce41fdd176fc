"""How far the brain's net normal estimate lags the net where the DVL measures it (a benchmark, not
a test): the measurement behind ``PayloadConfig.heading_lag_s``.

    .venv/bin/python benchmarks/bench_heading_lag.py [--yaw-deg 10] [--duration-s 400]
        [--current-mps 0.35] [--hs-m 1.0]

One band of the default inspection (3 m, its sea unless changed, fish). Against the truth of the
simulation: for every tick of net following, the true net normal where the DVL's boresight meets the net (the
place the plane fit measures: with the bow turned off the normal by guidance's look-ahead yaw it
is ahead of the vehicle's own point), and the brain's estimate ``psi_n_est_rad`` as the payload
records it. Prints, for shifts L, the median and mean of estimate(t) - truth(t - L); the lag is
the shift that zeroes the mean.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

import netpen
from netpen.frames import rotation_from_euler
from netpen.scenario import default_inspection_scenario
from netpen.sim.build import build_world


def footprint_normal_rad(net, pose, p_dvl_b_m) -> float:
    """True net normal heading (toward the net) where the DVL's boresight hits the net, rad (NaN: no hit)."""
    R = rotation_from_euler(*pose[3:6])
    o = pose[:3] + R @ p_dvl_b_m
    boresight = R[:, 0]
    r = net.ray_cast(o, boresight)
    if not math.isfinite(r):
        return math.nan
    hit = o + r * boresight
    # the nearest net point seen from just inside the hit: the normal there
    return net.distance_and_bearing(hit - 0.3 * np.array([boresight[0], boresight[1], 0.0]))[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--yaw-deg", type=float, default=10.0, help="guidance.look_ahead_yaw_deg")
    ap.add_argument("--duration-s", type=float, default=400.0)
    ap.add_argument(
        "--current-mps", type=float, default=None, help="current.speed_mps (default: the inspection's)"
    )
    ap.add_argument("--hs-m", type=float, default=None, help="waves.hs_m (default: the inspection's)")
    args = ap.parse_args()
    base = default_inspection_scenario().model_dump(exclude_none=True)
    base["mission"].update({"depths_m": [3.0]})
    base["guidance"]["look_ahead_yaw_deg"] = args.yaw_deg
    base["duration_s"] = args.duration_s
    if args.current_mps is not None:
        base["current"]["speed_mps"] = args.current_mps
    if args.hs_m is not None:
        base["waves"]["hs_m"] = args.hs_m
    s = netpen.scenario.scenario_from_dict(base, source="bench_heading_lag")
    res = netpen.simulate(s)
    net, pay, c = build_world(s).net, res.payload, res.columns
    t_s = np.asarray(c["t_s"])
    poses = np.stack([np.asarray(c[k]) for k in ("north_m", "east_m", "down_m", "roll_rad", "pitch_rad",
                                                   "yaw_rad")], axis=1)  # fmt: skip
    following = np.asarray(c["phase"]) == "follow"
    truth = np.array([footprint_normal_rad(net, poses[i], pay.p_dvl_b) if following[i] else math.nan
                      for i in range(len(t_s))])  # fmt: skip
    ok = np.isfinite(truth)
    t_true, psi_true = t_s[ok], np.unwrap(truth[ok])
    tr = pay.track_arrays()
    sel = (tr["following"] > 0) & (tr["t_s"] > t_true[0] + 2.0)
    print(f"look-ahead yaw {args.yaw_deg:g} deg, {sel.sum()} ticks of following")
    print("  shift L s   median(est - truth) deg   mean deg")
    for lag in np.arange(0.0, 1.21, 0.1):
        d = np.angle(
            np.exp(1j * (tr["psi_unwrapped_rad"][sel] - np.interp(tr["t_s"][sel] - lag, t_true, psi_true)))
        )
        print(f"  {lag:9.1f}   {np.degrees(np.median(d)):+22.3f}   {np.degrees(np.mean(d)):+8.3f}")


if __name__ == "__main__":
    main()
