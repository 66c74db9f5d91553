#!/usr/bin/env bash
# Head-to-head comparison of builds: alternates `swarm run` between binary sets, run by run,
# so a change of load on the machine hits every variant alike, and prints µs per step of each
# run and the median per variant. This is how BENCHMARKS.md's "what was tried" table was
# measured; on a noisy VM it resolves changes a single `swarm bench` cannot.
#
#   scripts/ab-binaries.sh N T_END ROUNDS DIR_A DIR_B [DIR_C ...]
#
# Each DIR holds a full set of binaries (swarm, swarm-agent, swarm-plant, swarm-coordinator),
# e.g. a copy of target/release/ before and after a change, or with one binary swapped.
# AB_ARGS adds flags to every run, e.g. AB_ARGS="--agents-per-process 25" or "--in-process".
set -euo pipefail
if [ $# -lt 5 ]; then
    sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi
n=$1 t_end=$2 rounds=$3
shift 3
topology=ring
[ "$n" = 3 ] && topology=star
for d in "$@"; do
    for b in swarm swarm-agent swarm-plant swarm-coordinator; do
        [ -x "$d/$b" ] || { echo "error: $d/$b is missing" >&2; exit 2; }
    done
done
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
results="$scratch/results"
for r in $(seq "$rounds"); do
    for d in "$@"; do
        out="$scratch/run"
        rm -rf "$out"
        # shellcheck disable=SC2086 # AB_ARGS is a list of flags
        if ! "$d/swarm" run --agents "$n" --topology "$topology" --t-end "$t_end" ${AB_ARGS:-} --quiet --out "$out" >/dev/null 2>&1; then
            echo "error: $d: run $r failed (see a manual run)" >&2
            exit 1
        fi
        read -r us cpu < <(python3 -c "
import json, sys
s = json.load(open(sys.argv[1]))
cpu = sum(p['user_s'] + p['sys_s'] for p in s.get('processes') or [])
print(round(s['timing']['us_per_step'], 1), round(1e6 * cpu / s['steps'], 1))" "$out/summary.json")
        echo "$d round $r: $us µs/step, $cpu µs of CPU/step"
        echo "$d $us $cpu" >>"$results"
    done
done
echo "medians (N = $n, $t_end s, $rounds rounds; CPU = all processes' user + sys, start-up included):"
median() { sort -n | awk '{ v[NR] = $1 } END { printf "%.1f", (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
for d in "$@"; do
    us=$(awk -v d="$d" '$1 == d { print $2 }' "$results" | median)
    cpu=$(awk -v d="$d" '$1 == d { print $3 }' "$results" | median)
    echo "  $d: $us µs/step, $cpu µs of CPU/step"
done
