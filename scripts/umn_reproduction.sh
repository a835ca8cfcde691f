#!/usr/bin/env bash
# Regenerates the "UMN reproduction" tables of README.md: the paper's default study and one
# variant per modelling option (specs/umn/variant_*.json), each simulated for the paper's four H0.
# Usage: scripts/umn_reproduction.sh > /tmp/umn.md   (then paste between the README markers;
# tests/simulate_cli.rs checks that every table in README.md equals the binary's output).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/gaincert
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for study in specs/umn/study.json specs/umn/variant_*.json; do
  echo "#### \`$study\`"
  echo
  # Exit 1 means some run is unstable: expected here, the table says which.
  "$bin" simulate "$study" --h0 0 0.0003 0.0005 0.0015 --boundary --markdown --criterion sampled --out "$out" || [ $? -eq 1 ]
  echo
done
