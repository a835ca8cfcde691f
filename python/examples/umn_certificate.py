"""The UMN certificate (the paper's case) and sigma(S) along its path, plotted with matplotlib.

    python python/examples/umn_certificate.py [--out sigma_s.png]

Run from the repository root. Without matplotlib it prints the numbers only.
"""

import argparse

import numpy as np

import gaincert


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="specs/umn/study.json")
    parser.add_argument("--out", default="sigma_s.png", help="the figure (PNG)")
    args = parser.parse_args()

    study = gaincert.Study.load(args.study)
    cert = study.certify()
    print(cert.message)
    print(f"eq. (19): H0 < {cert.max_certified_h0_m_per_n:.6g} m/N (guaranteed inf sigma_min(S))")
    if cert.max_sampled_certified_h0_m_per_n is not None:
        print(f"sampled loop: H0 <= {cert.max_sampled_certified_h0_m_per_n:.6g} m/N")

    # sigma(S) along the commanded path: the commanded joints of a run without the compensator.
    run = study.simulate(0.0)
    t = run.series["t_s"]
    q = run.series["q_desired"]
    s = gaincert.sensitivity(study.robot, study.kp, q, task=study.task,
                             characteristic_length_m=study.characteristic_length_m)
    # On an arc about the base a planar 2R arm keeps its elbow angle, and sigma(S) depends on
    # the elbow only: both curves are flat.
    print(f"{len(t)} controller samples: min sigma_min(S) {s['sigma_min_s'].min():.4g} m/N, "
          f"max sigma_max(S) {s['sigma_max_s'].max():.4g} m/N")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure")
        return
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, s["sigma_min_s"], label="σmin(S)")
    ax.plot(t, s["sigma_max_s"], label="σmax(S)")
    ax.axhline(cert.max_certified_h0_m_per_n, ls="--", c="k", lw=0.8, label="eq. (19) bound")
    ax.axhline(cert.proposed_h0_m_per_n, ls=":", c="r", label="proposed H0")
    if cert.max_sampled_certified_h0_m_per_n is not None:
        ax.axhline(cert.max_sampled_certified_h0_m_per_n, ls="-.", c="g", label="sampled-certified H0")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("m/N")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
