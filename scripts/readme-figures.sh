#!/usr/bin/env bash
# Regenerates the README's figures (docs/img/readme-*.png) from a fresh `swarm compare` of the
# paper scenario. Usage: scripts/readme-figures.sh   (from the repository root)
set -euo pipefail
cargo build --release --workspace
out=$(mktemp -d)/compare
./target/release/swarm compare --out "$out"
mkdir -p docs/img
for f in messages_vs_monitoring fig6_transformed_errors fig8_trigger_instants; do
    cp "$out/figures/$f.png" "docs/img/readme-$f.png"
done
# The x8-disturbance run's transformed errors: the self-adjusting boundaries opening.
x8=$(ls -d "$out"/runs/*x8*dstcm 2>/dev/null | head -1)
if [ -n "$x8" ]; then
    ./target/release/swarm report "$x8" --out "$out/x8-figures"
    cp "$out/x8-figures/fig6_transformed_errors.png" docs/img/readme-x8-transformed-errors.png
fi
echo "README figures updated from $out"
