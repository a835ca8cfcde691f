#!/usr/bin/env bash
# gaincert pre-commit hook: refuses a commit whose staged gain files lose the stability certificate.
#
# As a plain git hook:   cp docs/pre-commit-gaincert.sh .git/hooks/pre-commit && chmod +x .git/hooks/pre-commit
#   checks the STAGED content of every added/changed gain file.
# With the pre-commit framework (.pre-commit-config.yaml):
#   - repo: local
#     hooks:
#       - id: gaincert
#         name: gaincert check
#         entry: docs/pre-commit-gaincert.sh
#         language: script
#         files: '(^|/)(controllers[^/]*\.ya?ml|gains[^/]*\.json)$'
#   the framework passes the file names (it has stashed unstaged changes, so the files on disk are
#   the staged ones).
#
# Settings (environment): GAINCERT_STUDY (default specs/umn/study.json), GAINCERT_GAINS_REGEX,
# GAINCERT_CONTROLLER, GAINCERT_MARGIN (default 0), GAINCERT (the binary, default `gaincert`).
# Exit status: 0 when every file passes, 1 when a check failed, 2 on bad input (gaincert's codes).
set -uo pipefail

study="${GAINCERT_STUDY:-specs/umn/study.json}"
regex="${GAINCERT_GAINS_REGEX:-(^|/)(controllers[^/]*\.ya?ml|gains[^/]*\.json)$}"
gaincert="${GAINCERT:-gaincert}"
common=(check --study "$study" --margin "${GAINCERT_MARGIN:-0}")
if [ -n "${GAINCERT_CONTROLLER:-}" ]; then
  common+=(--controller "$GAINCERT_CONTROLLER")
fi

if ! command -v "$gaincert" > /dev/null 2>&1; then
  echo "gaincert pre-commit: \`$gaincert\` not found (cargo install --path . or set GAINCERT)" >&2
  exit 2
fi

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

status=0
check_one() { # $1: file to check, $2: name to show
  echo "gaincert: $2"
  "$gaincert" "${common[@]}" --gains "$1"
  local rc=$?
  if [ "$rc" -gt "$status" ]; then status=$rc; fi
}

if [ "$#" -gt 0 ]; then
  for f in "$@"; do
    check_one "$f" "$f"
  done
else
  mapfile -t files < <(git diff --cached --name-only --diff-filter=ACMR | grep -E "$regex" || true)
  for f in "${files[@]}"; do
    # The staged content, with the file's extension (it selects the format).
    staged="$tmp/$(echo "$f" | tr '/' '_')"
    git show ":$f" > "$staged"
    check_one "$staged" "$f (staged)"
  done
fi

if [ "$status" -ne 0 ]; then
  echo "gaincert pre-commit: commit refused (exit $status); see the checks above" >&2
fi
exit "$status"
