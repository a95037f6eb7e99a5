#!/usr/bin/env python3
"""Does a Treasure Hunt policy's Grad-CAM mass on the boxes track how much it learned?

Reads the `results.csv` of one or more `cb-train treasure-hunt` experiments
and prints, per onset over all their runs, the Spearman rank correlation of
the late Grad-CAM box mass (`gradcam_mass_late`) with the final items per
1,000 steps and with the time spent in the distraction, and of the change
from early to late with the final items; then, per method with at least 8
runs, the first of these within the method, and each method's mean late
mass. Standard library only.

    python3 scripts/gradcam-vs-learning.py docs/results/treasure-hunt/rooms-12-300-grid/results.csv \
        docs/results/treasure-hunt/rooms-12-300-rest-grid/results.csv
"""
import csv
import statistics
import sys


def ranks(values):
    """Ranks from 0, ties given their mean rank."""
    order = sorted(range(len(values)), key=lambda i: values[i])
    out = [0.0] * len(values)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and values[order[j + 1]] == values[order[i]]:
            j += 1
        for k in range(i, j + 1):
            out[order[k]] = (i + j) / 2
        i = j + 1
    return out


def spearman(a, b):
    return statistics.correlation(ranks(a), ranks(b))


def main(paths):
    if not paths:
        sys.exit(__doc__)
    rows = []
    for p in paths:
        with open(p, newline="") as f:
            rows += list(csv.DictReader(f))
    for onset in sorted({r["onset"] for r in rows}):
        runs = [r for r in rows if r["onset"] == onset]
        late = [float(r["gradcam_mass_late"]) for r in runs]
        early = [float(r["gradcam_mass_early"]) for r in runs]
        items = [float(r["final_items_per_1k"]) for r in runs]
        distracted = [float(r["final_distracted"]) for r in runs]
        rise = [b - a for a, b in zip(early, late)]
        print(
            f"{onset}: {len(runs)} runs; Spearman of the late box mass with final items "
            f"{spearman(late, items):+.2f}, with time in the distraction "
            f"{spearman(late, distracted):+.2f}; of its change from early to late with final "
            f"items {spearman(rise, items):+.2f}"
        )
        for method in sorted({r["method"] for r in runs}):
            own = [r for r in runs if r["method"] == method]
            mass = [float(r["gradcam_mass_late"]) for r in own]
            line = f"  {method}: {len(own)} runs, mean late mass {statistics.mean(mass):.3f}"
            if len(own) >= 8:
                got = [float(r["final_items_per_1k"]) for r in own]
                line += f", Spearman with final items within the method {spearman(mass, got):+.2f}"
            print(line)


if __name__ == "__main__":
    main(sys.argv[1:])
