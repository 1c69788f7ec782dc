#!/usr/bin/env bash
# The engine's speed at two commits, on a shared machine whose speed wanders from run to run.
# Builds `cargo bench --bench simulate` at each commit (each in its own work tree and target
# directory, kept for the next call), then runs the two binaries alternately, ROUNDS times
# each, in the bench's one-run mode (ROTORDIAG_BENCH_ONCE=1: one simulation of the paper's
# point, 2 s transient + 2 s record). Prints, per commit, the integration's wall time per
# simulated second, ms: the fastest run, the first quartile and the median. A difference
# that the fastest runs and the quartiles agree on is the code's; one that only the medians
# show is the machine's.
#
#   bash scripts/compare-engines.sh BEFORE [AFTER] [ROUNDS]     (AFTER: HEAD, ROUNDS: 15)
#
# The first call builds each commit's bench in release (a few minutes each); later calls
# reuse the builds. Work trees live under ${TMPDIR:-/tmp}/rotordiag-compare; remove them with
# `git worktree remove`.
set -euo pipefail
cd "$(dirname "$0")/.."
before=${1:?usage: compare-engines.sh BEFORE [AFTER] [ROUNDS]}
after=${2:-HEAD}
rounds=${3:-15}
# The bench's simulated time per run, s (its request's transient + record).
simulated=4
work=${TMPDIR:-/tmp}/rotordiag-compare
mkdir -p "$work"

# The path of the simulate bench built at commit $1.
bench_at() {
    local commit tree
    commit=$(git rev-parse --short "$1")
    tree="$work/$commit"
    [ -d "$tree" ] || git worktree add --detach --quiet "$tree" "$commit"
    (cd "$tree" && CARGO_TARGET_DIR="$tree/target" cargo bench --bench simulate --no-run \
        --message-format=json 2>/dev/null) | python3 -c '
import json, sys
for line in sys.stdin:
    artifact = json.loads(line)
    target = artifact.get("target", {})
    if target.get("name") == "simulate" and "bench" in target.get("kind", []):
        print(artifact["executable"])'
}

# The integration's wall time of one run of bench $1, ms per simulated second.
one_run() {
    ROTORDIAG_BENCH_ONCE=1 "$1" | sed -nE 's/.*wall_seconds: ([0-9.e-]+).*/\1/p' |
        awk -v s="$simulated" '{ printf "%.3f\n", $1 * 1e3 / s }'
}

binaries=("$(bench_at "$before")" "$(bench_at "$after")")
names=("$before" "$after")
times=("" "")
for _ in $(seq "$rounds"); do
    for k in 0 1; do
        times[k]+="$(one_run "${binaries[k]}") "
    done
done
for k in 0 1; do
    echo "${times[k]}" | tr ' ' '\n' | grep . | sort -g | awk -v name="${names[k]}" '
        { t[NR] = $1 }
        END { printf "%-12s fastest %.2f  first quartile %.2f  median %.2f ms per simulated second (%d runs)\n",
              name, t[1], t[int((NR + 3) / 4)], t[int((NR + 1) / 2)], NR }'
done
