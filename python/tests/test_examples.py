"""The examples run (figures only where matplotlib is installed, Pinocchio only where it is)."""

import os
import subprocess
import sys

import pytest

from conftest import ROOT

EXAMPLES = sorted((ROOT / "python" / "examples").glob("*.py"))


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.stem)
def test_example_runs(example, tmp_path):
    args = [sys.executable, str(example)]
    if example.stem == "umn_certificate":
        args += ["--out", str(tmp_path / "sigma_s.png")]
    p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, env={**os.environ, "MPLBACKEND": "Agg"})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip()
