#!/usr/bin/env python3
"""The table of docs/model.md §15.4 from `swarm sweep` tables: per grid point, broadcasts, the
worst follower's velocity RMSE against the true command, and how many seeds fail (§15.3: that
RMSE above twice the same seed's with every UAV knowing the command, flown periodic).

    scripts/communication-table.py KNOWN_SWEEP_DIR SWEEP_DIR... [--leaders 1]
"""
import csv
import math
import sys
from collections import defaultdict

T95 = {19: 2.093, 9: 2.262, 4: 2.776}  # Student-t 97.5 % quantiles by degrees of freedom


def rows(d):
    with open(f"{d}/sweep.csv", newline="") as f:
        yield from csv.DictReader(f)


def worst_follower(d, leaders):
    """(point label, seed) -> (broadcasts, worst follower velocity RMSE)."""
    out = {}
    for r in rows(d):
        if r["channel"] != "velocity" or int(r["uav"]) in leaders:
            continue
        keys = [k for k in r if k not in SKIP]
        label = ", ".join(f"{k}={r[k]}" for k in keys)
        key = (label, int(r["seed"]))
        rmse = float(r["rmse"]) if r["status"] == "completed" else math.inf
        b, w = out.get(key, (int(r["broadcasts_sent"]), 0.0))
        out[key] = (b, max(w, rmse))
    return out


SKIP = {"run_id", "point", "seed", "rep", "status", "diverged", "broadcasts_sent", "uav", "alive",
        "channel", "triggers", "monitoring", "triggers_window", "monitoring_window", "violations",
        "min_interval_s", "avg_interval_s", "avg_interval_paper_s", "reduction_pct", "ise", "itse",
        "iae", "itae", "mp", "ts", "rmse", "min_margin", "trajectory_sha256"}


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    leaders = {1}
    known = {seed: w for (_, seed), (_, w) in worst_follower(args[0], leaders).items()}
    print("| grid point | broadcasts (mean) | worst follower V RMSE, m/s (mean, 95 % t CI) | seeds failing |")
    print("|---|---:|---|---:|")
    ceiling = sum(known.values()) / len(known)
    print(f"| every UAV knows the command, periodic | — | {ceiling:.3f} | — |")
    for d in args[1:]:
        points = defaultdict(list)
        for (label, seed), (b, w) in worst_follower(d, leaders).items():
            points[label].append((seed, b, w))
        for label, runs in points.items():
            ws = [w for _, _, w in runs]
            n = len(ws)
            mean = sum(ws) / n
            sd = math.sqrt(sum((w - mean) ** 2 for w in ws) / (n - 1)) if n > 1 else 0.0
            half = T95.get(n - 1, 2.0) * sd / math.sqrt(n)
            fails = sum(w > 2 * known[s] for s, _, w in runs)
            b = sum(b for _, b, _ in runs) / n
            print(f"| {label} | {b:.0f} | {mean:.3f} [{mean - half:.3f}, {mean + half:.3f}] | {fails}/{n} |")


main()
