"""Shared set-up: the repository root as the working directory (the committed specs are read by
the same relative paths as the command line is given), and the command-line binary."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def at_root(monkeypatch):
    monkeypatch.chdir(ROOT)


def _binary():
    given = os.environ.get("GAINCERT_BIN")
    if given:
        return pathlib.Path(given)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    if not target.is_absolute():
        target = ROOT / target
    return target / "release" / "gaincert"


@pytest.fixture(scope="session")
def gaincert_bin():
    """The release binary the Rust tests built (``GAINCERT_BIN`` overrides)."""
    path = _binary()
    if not path.exists():
        pytest.fail(f"{path} is missing: run `cargo build --release` first (or set GAINCERT_BIN)")
    return path


def run_cli(binary, *args, out_dir=None):
    """Runs the command line from the repository root; returns (exit code, stdout)."""
    p = subprocess.run([str(binary), *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    return p.returncode, p.stdout
