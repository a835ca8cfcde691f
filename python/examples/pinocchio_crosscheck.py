"""Cross-check gaincert's Panda Jacobians against Pinocchio (`pip install pin`), where installed.

    python python/examples/pinocchio_crosscheck.py

Run from the repository root; exits 0 with a note when Pinocchio is not installed.
"""

import sys

import numpy as np

import gaincert

URDF = "specs/panda/panda.urdf"


def main():
    try:
        import pinocchio as pin
    except ImportError:
        print("pinocchio is not installed (pip install pin): skipped")
        return 0
    robot = gaincert.Robot.from_urdf(URDF, "panda_link0", "panda_hand_tcp")
    model = pin.buildModelFromUrdf(URDF)
    data = model.createData()
    frame = model.getFrameId("panda_hand_tcp")
    # Pinocchio's configuration holds only the revolute joints of the chain (the fingers are
    # prismatic joints outside it): keep the first robot.dof entries, the rest at zero.
    lim = robot.joint_limits
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(200):
        q = lim[:, 0] + rng.random(robot.dof) * (lim[:, 1] - lim[:, 0])
        qp = pin.neutral(model)
        qp[: robot.dof] = q
        jp = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)[:3, : robot.dof]
        jg = robot.jacobian(q)
        worst = max(worst, float(np.abs(jp - jg).max()))
        pin.framesForwardKinematics(model, data, qp)
        worst = max(worst, float(np.abs(data.oMf[frame].translation - robot.fk(q)).max()))
    print(f"200 configurations: largest difference from Pinocchio {worst:.3e} (m, m/rad)")
    return 0 if worst < 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
