#!/usr/bin/env bash
# Side by side: the bare iceoryx2 lockstep loop (swarm-floor, no physics) and `swarm run`,
# µs per step for N in {3, 10, 30, 100}, with their ratio. Usage: scripts/bench-ipc.sh [REPEATS]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace -q
bin=target/release
reps=${1:-3}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
median() { sort -n | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
printf "%-5s %-10s %-8s %12s %12s %8s\n" N placement wait floor_us swarm_us ratio
for n in 3 10 30 100; do
  steps=$(( n >= 100 ? 1000 : 3000 ))
  t_end=$(awk "BEGIN{print $steps*0.005}")
  for cfg in "auto auto" "none block" "one-core block"; do
    set -- $cfg
    pin=$1; wait=$2
    # auto = spread + spin on a machine with >= 2 CPUs (launch/src/run.rs, `policy`)
    fpin=$pin; [ "$pin" = auto ] && fpin=spread
    fwait=$wait; [ "$wait" = auto ] && fwait=spin-then-block; [ "$fwait" = spin ] && fwait=spin-then-block
    f=$(for i in $(seq "$reps"); do "$bin/swarm-floor" --agents "$n" --steps "$steps" --pin "$fpin" --wait "$fwait" | sed 's/.*"us_per_step":\([0-9.]*\).*/\1/'; done | median)
    s=$(for i in $(seq "$reps"); do rm -rf "$tmp/r"; "$bin/swarm" run --agents "$n" --topology ring --t-end "$t_end" --placement "$pin" --wait "$wait" --quiet --out "$tmp/r"; python3 -c "import json;print(json.load(open('$tmp/r/summary.json'))['timing']['us_per_step'])"; done | median)
    printf "%-5s %-10s %-8s %12.1f %12.1f %8.2f\n" "$n" "$pin" "$wait" "$f" "$s" "$(awk "BEGIN{print $s/$f}")"
  done
done
