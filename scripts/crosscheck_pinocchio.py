#!/usr/bin/env python3
"""Dev-only cross-check of gaincert's forward kinematics and Jacobian against Pinocchio.

Not run by CI. Needs `pip install pin numpy`.

    python3 scripts/crosscheck_pinocchio.py [--n 5] [--seed 1] > pinocchio.json
    python3 scripts/crosscheck_pinocchio.py --compare ours.json

Loads specs/panda/panda.urdf and specs/ur5/ur5_robot.urdf, and at a few random
configurations (uniform within the joint limits, seeded) prints as JSON, per chain: the arm's
joint names, and per configuration q (chain order), the tip frame's world position (m) and the
world-aligned (LOCAL_WORLD_ALIGNED) Jacobian of the tip frame's origin, rows vx vy vz wx wy wz,
one column per chain joint (joints off the chain, e.g. the Panda fingers, are held at 0 and
left out). That Jacobian is what gaincert's `kinematics::jacobian` computes: `lin` = rows 0-2,
`ang` = rows 3-5.

With --compare FILE, FILE must hold the same structure (same chains, same q, e.g. produced by
a throwaway Rust test that reads this script's output); the script prints the largest
differences in position (m), linear columns and angular columns.
"""

import argparse
import json
import os
import sys

import numpy as np
import pinocchio as pin

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")

CHAINS = [
    {
        "name": "panda_link0-panda_hand_tcp",
        "urdf": "specs/panda/panda.urdf",
        "tip": "panda_hand_tcp",
        "joints": [f"panda_joint{i}" for i in range(1, 8)],
    },
    {
        "name": "panda_link0-panda_link8",
        "urdf": "specs/panda/panda.urdf",
        "tip": "panda_link8",
        "joints": [f"panda_joint{i}" for i in range(1, 8)],
    },
    {
        "name": "base_link-tool0",
        "urdf": "specs/ur5/ur5_robot.urdf",
        "tip": "tool0",
        "joints": [
            "shoulder_pan_joint",
            "shoulder_lift_joint",
            "elbow_joint",
            "wrist_1_joint",
            "wrist_2_joint",
            "wrist_3_joint",
        ],
    },
]


def evaluate(chain, qs):
    """Tip position and world-aligned Jacobian columns of the chain joints at each q."""
    model = pin.buildModelFromUrdf(os.path.join(ROOT, chain["urdf"]))
    data = model.createData()
    frame = model.getFrameId(chain["tip"])
    if frame >= model.nframes:
        raise SystemExit(f"{chain['urdf']}: no frame {chain['tip']}")
    ids = [model.getJointId(j) for j in chain["joints"]]
    idx_q = [model.joints[i].idx_q for i in ids]
    idx_v = [model.joints[i].idx_v for i in ids]
    out = []
    for q in qs:
        q_full = pin.neutral(model)
        q_full[idx_q] = q
        pin.forwardKinematics(model, data, q_full)
        pin.updateFramePlacements(model, data)
        jac = pin.computeFrameJacobian(model, data, q_full, frame, pin.LOCAL_WORLD_ALIGNED)[:, idx_v]
        out.append(
            {
                "q": list(map(float, q)),
                "world_tip_m": data.oMf[frame].translation.tolist(),
                "lin": jac[:3].T.tolist(),
                "ang": jac[3:].T.tolist(),
            }
        )
    return out


def random_qs(chain, n, rng):
    model = pin.buildModelFromUrdf(os.path.join(ROOT, chain["urdf"]))
    ids = [model.getJointId(j) for j in chain["joints"]]
    lo = np.array([model.lowerPositionLimit[model.joints[i].idx_q] for i in ids])
    hi = np.array([model.upperPositionLimit[model.joints[i].idx_q] for i in ids])
    return [lo + rng.random(len(ids)) * (hi - lo) for _ in range(n)]


def compare(theirs, ours):
    worst = {"position_m": 0.0, "lin": 0.0, "ang": 0.0}
    for name, a in theirs.items():
        b = ours[name]
        if a["joints"] != b["joints"]:
            raise SystemExit(f"{name}: joint order differs: {a['joints']} vs {b['joints']}")
        for ca, cb in zip(a["configs"], b["configs"], strict=True):
            if not np.allclose(ca["q"], cb["q"], rtol=0, atol=1e-15):
                raise SystemExit(f"{name}: configurations differ")
            for key, w in (("world_tip_m", "position_m"), ("lin", "lin"), ("ang", "ang")):
                d = float(np.max(np.abs(np.array(ca[key]) - np.array(cb[key]))))
                worst[w] = max(worst[w], d)
                worst[f"{name}.{w}"] = max(worst.get(f"{name}.{w}", 0.0), d)
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=5, help="configurations per chain")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--compare", metavar="FILE", help="JSON of our values to compare against")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    result = {}
    for chain in CHAINS:
        qs = random_qs(chain, args.n, rng)
        result[chain["name"]] = {"joints": chain["joints"], "configs": evaluate(chain, qs)}
    if args.compare:
        with open(args.compare) as f:
            ours = json.load(f)
        json.dump(compare(result, ours), sys.stdout, indent=2)
    else:
        json.dump(result, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
