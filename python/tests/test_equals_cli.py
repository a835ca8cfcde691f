"""The Python package gives the command line's documents: same code, same numbers."""

import csv
import json

import numpy as np
import pytest

import gaincert
from conftest import run_cli

UMN = "specs/umn/study.json"
PANDA = "specs/panda/study.json"


def test_umn_certificate_equals_the_cli_json(gaincert_bin, tmp_path):
    code, out = run_cli(gaincert_bin, "certify", UMN, "--json", "--out", tmp_path)
    cert = gaincert.Study.load(UMN).certify()
    assert cert.to_dict() == json.loads(out)
    # The UMN default is a finding, not a failed build: 0.0003 is not certified for the
    # sampled controller (exit 1).
    assert code == 1 and cert.passed is False
    assert cert.criterion == "sampled" and cert.eq19_certified and not cert.proposed_certified
    assert cert.max_sampled_certified_h0_m_per_n < cert.proposed_h0_m_per_n < cert.max_certified_h0_m_per_n


def test_panda_eq19_certificate_with_overrides_equals_the_cli_json(gaincert_bin, tmp_path):
    code, out = run_cli(
        gaincert_bin, "certify", PANDA, "--criterion", "eq19", "--set", "certificate.tolerance=0.01",
        "--h0", "0.001", "0.0001", "--json", "--out", tmp_path,
    )
    study = gaincert.Study.load(PANDA, set={"certificate.tolerance": 0.01})
    cert = study.certify(h0=[0.001, 0.0001], criterion="eq19")
    assert cert.to_dict() == json.loads(out)
    assert cert.passed == (code == 0)
    assert cert.proposed_h0_m_per_n == 0.001
    # The typed attributes read the same document.
    doc = cert.to_dict()
    assert cert.inf_sigma_min_s_lower_bound_m_per_n == doc["sensitivity"]["inf_sigma_min_s_lower_bound"]
    assert cert.inf_sigma_min_s_lower_bound_m_per_n <= cert.inf_sigma_min_s_m_per_n
    assert cert.singular_margin_rad == doc["singularity"]["margin_rad"] > 0


def test_simulation_summary_and_series_equal_the_cli_files(gaincert_bin, tmp_path):
    code, out = run_cli(gaincert_bin, "simulate", UMN, "--h0", "0", "--json", "--out", tmp_path)
    run = gaincert.Study.load(UMN).simulate(0.0)
    assert run.summary == json.loads(out)
    assert run.verdict == "stable" and code == 0
    with open(tmp_path / "sim_h0_0" / "timeseries.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(run.series["t_s"]) == run.summary["timeseries_rows"]
    t = np.array([float(r["t_s"]) for r in rows])
    fn = np.array([float(r["normal_force_n"]) for r in rows])
    # The CSV writes each f64 in its shortest round-trip form: equal bit for bit.
    np.testing.assert_array_equal(t, run.series["t_s"])
    np.testing.assert_array_equal(fn, run.series["normal_force_n"])
    n = 2
    assert run.series["q"].shape == (len(t), n) and run.series["tip_world_m"].shape == (len(t), 3)


def test_check_document_equals_the_cli_report(gaincert_bin):
    args = ["--gains", "specs/umn/gains.json", "--criterion", "eq19", "--margin", "0.05"]
    code, out = run_cli(gaincert_bin, "check", "--study", UMN, *args, "--format", "json")
    result = gaincert.Study.load(UMN).check("specs/umn/gains.json", criterion="eq19", margin=0.05)
    assert result.document == json.loads(out)
    assert result.passed == (code == 0) == result.document["passed"]


def test_audit_rows_equal_the_cli_rows(gaincert_bin, tmp_path):
    cli_out = tmp_path / "cli.jsonl"
    code, _ = run_cli(
        gaincert_bin, "audit", "--study", PANDA, "--generate", "12", "--seed", "3", "--criterion", "eq19",
        "--out", cli_out,
    )
    py_out = tmp_path / "py.jsonl"
    result = gaincert.audit(PANDA, generate=12, seed=3, criterion="eq19", out=py_out)
    cli_rows = [json.loads(line) for line in cli_out.read_text().splitlines()[1:]]
    assert result.document["rows"] == cli_rows
    assert result.passed == (code == 0)
    assert result.document["summary"]["rows"] == 12
    assert (tmp_path / "py.h0.svg").exists()


def test_optimize_document_equals_the_cli_report(gaincert_bin, tmp_path):
    common = dict(certify_h0=0.0002, kp_min=50, kp_max={"joint1": 2000, "joint3": 800})
    code, out = run_cli(
        gaincert_bin, "optimize", UMN, "--certify-h0", "0.0002", "--kp-min", "50", "--kp-max", "joint1=2000",
        "--kp-max", "joint3=800", "--no-validate", "--json", "--out", tmp_path / "cli_gains.json",
    )
    result = gaincert.Study.load(UMN).optimize(**common, no_validate=True, out=tmp_path / "py_gains.json")
    cli = json.loads(out)
    doc = result.document
    for d in (cli, doc):
        # The files differ by name; the solver's wall times differ run to run.
        d.pop("written")
        d["solution"].pop("solve_time_s")
        d["solution"].pop("total_time_s")
    assert doc == cli
    assert result.passed == (code == 0)
