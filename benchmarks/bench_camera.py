"""Milliseconds per rendered 960 x 540 frame of the net camera (one core, after warm-up).

python benchmarks/bench_camera.py [frames]
"""

import sys
import time

import numpy as np

from netpen.study.detector_evaluation import view_pose
from netpen.world.camera import CameraParams, NetCamera
from netpen.world.damage import random_damage
from netpen.world.nets import cage_net


def main(n: int = 30) -> None:
    net = cage_net()
    damage = random_damage(net, 20, seed=1, arc_range_m=(18.0, 22.0), depth_range_m=(4.0, 8.0))
    cam = NetCamera(CameraParams())
    nu = np.array([0.2, 0.05, 0.0, 0.0, 0.0, 0.05])
    poses = [view_pose(net, 20.0 + 0.05 * k, 6.0, 2.5, yaw_off_deg=10.0) for k in range(n)]
    cam.render(poses[0], nu, net, damage)  # compile (cached on disk) and warm up
    for label, dmg_k, nu_k in (
        ("clean, at rest", None, None),
        ("20 holes + distractors, moving", damage, nu),
    ):
        t0 = time.perf_counter()
        for eta in poses:
            cam.render(eta, nu_k, net, dmg_k)
        print(f"{label:32s} {1e3 * (time.perf_counter() - t0) / n:6.1f} ms/frame")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
