"""A gain sweep in a loop: scale the study's Kp and gate every proposal with `check`, as a tuning
script would before it deploys gains.

    python python/examples/gain_sweep.py

Run from the repository root. Softer gains raise inf sigma_min(S) = inf sigma_min(J Kp^-1 J^T),
so they admit a larger compensator gain H0; stiffer gains lower it until H0 = 0.0003 m/N fails
eq. (19).
"""

import json
import pathlib
import tempfile

import numpy as np

import gaincert


def main():
    study = gaincert.Study.load("specs/umn/study.json")
    names = study.robot.joint_names
    kp0 = study.kp
    kv0 = np.array([35.0, 13.1])
    print(" scale  Kp (N m/rad)      certified inf sigma_min(S) (m/N)  check at H0 = 0.0003 (eq. 19)")
    with tempfile.TemporaryDirectory() as tmp:
        for scale in [0.5, 0.75, 1.0, 1.1, 1.25, 1.5]:
            kp = kp0 * scale
            # Kv scaled by sqrt(scale) keeps each joint's damping ratio.
            kv = kv0 * np.sqrt(scale)
            path = pathlib.Path(tmp) / f"gains_{scale}.json"
            path.write_text(json.dumps({"kp": dict(zip(names, kp.tolist())), "kv": dict(zip(names, kv.tolist()))}))
            result = study.check(path, criterion="eq19")
            h0_check = next(c for c in result.document["trajectories"][0]["checks"] if c["id"] == "h0_certified")
            verdict = "pass" if result.passed else "FAIL"
            print(f" {scale:5.2f}  {kp[0]:7.1f} {kp[1]:7.1f}   {h0_check['value']:.6e}                      {verdict}")


if __name__ == "__main__":
    main()
