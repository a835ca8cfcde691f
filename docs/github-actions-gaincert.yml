# gaincert CI gate: copy to .github/workflows/gaincert.yml.
#
# On every pull request that changes a gain file, runs `gaincert check` on each changed file:
# - annotations (`::error`) on the gain entry's line in the PR diff when a check fails;
# - a baseline from the same file on the PR's base branch: the check also fails when the certified
#   H0 bound or the singular margin fell by more than GAINCERT_MAX_REGRESSION percent;
# - JUnit XML per file, uploaded as an artifact (for test-report actions or dashboards).
# Exit codes of gaincert: 0 all checks pass, 1 a check failed, 2 bad input. The job fails on 1 and 2.
name: gaincert

on:
  pull_request:
    paths:
      - '**/controllers*.yaml'
      - '**/controllers*.yml'
      - '**/gains*.json'

permissions:
  contents: read

jobs:
  gaincert:
    runs-on: ubuntu-latest
    env:
      # The study the gains are checked against (robot, trajectories, proposed H0).
      GAINCERT_STUDY: specs/umn/study.json
      # Which changed files are gain files (extended regular expression on the repository path).
      GAINCERT_GAINS_REGEX: '(^|/)(controllers[^/]*\.ya?ml|gains[^/]*\.json)$'
      # ros2_control: the controller to read when a file holds several with gains (empty: the only one).
      GAINCERT_CONTROLLER: ''
      # Relative margin on H0 (0.1 = H0·1.1 must be certified) and allowed fall against the base branch (%).
      GAINCERT_MARGIN: '0'
      GAINCERT_MAX_REGRESSION: '5'
    steps:
      - uses: actions/checkout@v4
        with:
          fetch-depth: 0  # the base branch's gain files serve as baselines

      - uses: dtolnay/rust-toolchain@stable

      - uses: Swatinem/rust-cache@v2

      - name: Install gaincert
        # In the gaincert repository itself. From another repository use e.g.
        #   cargo install --locked --git https://github.com/<owner>/gaincert gaincert --root "$RUNNER_TEMP/gaincert"
        run: |
          cargo install --locked --path . --root "$RUNNER_TEMP/gaincert"
          echo "$RUNNER_TEMP/gaincert/bin" >> "$GITHUB_PATH"

      - name: Check changed gain files
        shell: bash
        run: |
          set -uo pipefail
          base="${{ github.event.pull_request.base.sha }}"
          mapfile -t files < <(git diff --name-only --diff-filter=AMR "$base"...HEAD | grep -E "$GAINCERT_GAINS_REGEX" || true)
          if [ "${#files[@]}" -eq 0 ]; then
            echo "gaincert: no gain file changed"
            exit 0
          fi
          mkdir -p gaincert-reports
          common=(--study "$GAINCERT_STUDY" --margin "$GAINCERT_MARGIN")
          if [ -n "$GAINCERT_CONTROLLER" ]; then
            common+=(--controller "$GAINCERT_CONTROLLER")
          fi
          status=0
          for f in "${files[@]}"; do
            echo "::group::gaincert check $f"
            extra=()
            # Baseline: the file as it is on the base branch, checked against the same study.
            if git cat-file -e "$base:$f" 2>/dev/null; then
              old="$RUNNER_TEMP/base.${f##*.}"
              git show "$base:$f" > "$old"
              gaincert check "${common[@]}" --gains "$old" --format json > "$RUNNER_TEMP/baseline.json"
              rc=$?
              # 0 or 1: a complete report (1: the base branch already failed a check); 2: unusable.
              if [ "$rc" -le 1 ]; then
                extra=(--baseline "$RUNNER_TEMP/baseline.json" --max-regression "$GAINCERT_MAX_REGRESSION")
              else
                echo "gaincert: $f on the base branch is not a valid gain file: no baseline"
              fi
            fi
            gaincert check "${common[@]}" --gains "$f" "${extra[@]}" --format github
            rc=$?
            if [ "$rc" -gt "$status" ]; then status=$rc; fi
            gaincert check "${common[@]}" --gains "$f" "${extra[@]}" --format junit \
              > "gaincert-reports/$(echo "$f" | tr '/' '_').xml" || true
            echo "::endgroup::"
          done
          exit "$status"

      - name: Upload JUnit reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: gaincert-junit
          path: gaincert-reports/
          if-no-files-found: ignore
