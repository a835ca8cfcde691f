"""`sensitivity` on 10^6 Panda configurations keeps up with `gaincert scan` (within 20 %)."""

import time

import numpy as np

import gaincert
from conftest import run_cli

COUNT = 1_000_000


def best_of(times, f):
    best = float("inf")
    for _ in range(times):
        t0 = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t0)
    return best


def test_sensitivity_throughput_within_20_percent_of_scan(gaincert_bin):
    robot = gaincert.Robot.from_urdf("specs/panda/panda.urdf", "panda_link0", "panda_hand_tcp")
    kp = [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
    lim = robot.joint_limits
    q = lim[:, 0] + np.random.default_rng(1).random((COUNT, robot.dof)) * (lim[:, 1] - lim[:, 0])
    scan = [
        "scan", "--robot", "specs/panda/panda.urdf", "--base", "panda_link0", "--tip", "panda_hand_tcp",
        "--gains", "specs/panda/gains.json", "--box", "--random", str(COUNT), "--seed", "1", "--json",
    ]

    def cli():
        code, _ = run_cli(gaincert_bin, *scan)
        assert code == 0

    # Interleaved best of three: the machine's speed drifts.
    t_py, t_cli = float("inf"), float("inf")
    for _ in range(3):
        t_py = min(t_py, best_of(1, lambda: gaincert.sensitivity(robot, kp, q)))
        t_cli = min(t_cli, best_of(1, cli))
    print(f"sensitivity {COUNT} configurations: {t_py:.3f} s; gaincert scan: {t_cli:.3f} s")
    assert t_py <= 1.2 * t_cli
