#!/usr/bin/env bash
# Side by side: the IPC floor (the run's processes with their null work, no physics), `swarm run` across
# processes and the in-process run, µs per step for N in {3, 10, 30, 100}, with the ratio to
# the floor — now `swarm bench` (docs/BENCHMARKS.md). This script builds the release binaries
# and passes its arguments on.
#
# Usage: scripts/bench-ipc.sh [REPEATS] [swarm bench flags…]
#   scripts/bench-ipc.sh                      # 3 repeats, default policy, 30 s runs
#   scripts/bench-ipc.sh 3 --policy-sweep     # every placement × wait per N
#   scripts/bench-ipc.sh 1 --quick --agents 3,10
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace -q
args=()
# Old interface: a bare number is the repeat count.
if [[ $# -gt 0 && $1 =~ ^[0-9]+$ ]]; then
  args+=(--repeat "$1")
  shift
fi
exec target/release/swarm bench "${args[@]}" "$@"
