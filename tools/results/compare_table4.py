#!/usr/bin/env python3
"""Table 4 of two sets of policies side by side, cell by cell: each set's mean
success over its policies, their difference, and every policy's value.

    python3 tools/results/compare_table4.py --a parity=DIR,DIR,DIR --b fast=DIR,DIR,DIR > twins.md

Each DIR is a `beltgrasp reproduce table4 --out DIR` folder (its table4.json);
the i-th DIR of --a and of --b are twins (the same seed), so their cells are
differenced pairwise too. The interval of each cell's difference is Newcombe's
hybrid score interval (95 %) on the episodes pooled over each set's policies:
what the episodes' sampling leaves uncertain, not the spread between seeds.
Prints markdown and, last, one JSON line with the largest shortfall of --b
against --a over the cells (mean and worst pair) and the cells whose whole
interval lies more than 2 points below.
"""
import argparse
import json
import math
import os
import sys

Z95 = 1.959964


def cells(folder):
    path = os.path.join(folder, "table4.json")
    try:
        with open(path) as f:
            report = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"compare_table4.py: {path}: {e}")
    return {row["name"]: (row["success_pct"], report["episodes"]) for row in report["rows"]}


def wilson(successes, n, z=Z95):
    """Wilson's score interval of a proportion, as fractions."""
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return centre - half, centre + half


def difference_interval(a, b):
    """Newcombe's hybrid score interval of b's proportion minus a's, in points;
    a and b are (successes, episodes)."""
    (xa, na), (xb, nb) = a, b
    pa, pb = xa / na, xb / nb
    (la, ua), (lb, ub) = wilson(xa, na), wilson(xb, nb)
    d = pb - pa
    low = d - math.sqrt((pb - lb) ** 2 + (ua - pa) ** 2)
    high = d + math.sqrt((ub - pb) ** 2 + (pa - la) ** 2)
    return 100 * low, 100 * high


def pooled(values):
    """(successes, episodes) over policies of (success_pct, episodes)."""
    return sum(round(pct * n / 100) for pct, n in values), sum(n for _, n in values)


def side(arg):
    label, _, dirs = arg.partition("=")
    if not dirs:
        sys.exit(f"compare_table4.py: {arg!r} is not LABEL=DIR,DIR,...")
    return label, [cells(d) for d in dirs.split(",")]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--a", required=True, help="LABEL=DIR,DIR,...: the reference set")
    p.add_argument("--b", required=True, help="LABEL=DIR,DIR,...: the set compared with it")
    args = p.parse_args()
    (la, a), (lb, b) = side(args.a), side(args.b)
    if len(a) != len(b):
        sys.exit(f"compare_table4.py: {len(a)} policies in --a, {len(b)} in --b: twins go in pairs")
    names = list(a[0])
    for t in a + b:
        if list(t) != names:
            sys.exit("compare_table4.py: the tables do not have the same cells")
    mean = lambda v: sum(v) / len(v)
    print(f"| cell | {la} (mean) | {lb} (mean) | {lb} - {la} | 95 % interval (episodes) | {la} (each) | {lb} (each) | worst pair |")
    print("|---|---|---|---|---|---|---|---|")
    shortfall_mean, shortfall_pair, clearly_below = 0.0, 0.0, []
    for n in names:
        va, vb = [t[n][0] for t in a], [t[n][0] for t in b]
        d = mean(vb) - mean(va)
        low, high = difference_interval(pooled([t[n] for t in a]), pooled([t[n] for t in b]))
        if high < -2.0:
            clearly_below.append(n)
        worst = min(y - x for x, y in zip(va, vb))
        shortfall_mean, shortfall_pair = max(shortfall_mean, -d), max(shortfall_pair, -worst)
        each = lambda v: ", ".join(f"{x:.0f}" for x in v)
        print(f"| {n} | {mean(va):.1f} | {mean(vb):.1f} | {d:+.1f} | {low:+.1f} to {high:+.1f} | {each(va)} | {each(vb)} | {worst:+.0f} |")
    overall = mean([mean([t[n][0] for t in b]) for n in names]) - mean([mean([t[n][0] for t in a]) for n in names])
    print(f"\nOver all cells: {lb} - {la} = {overall:+.1f} points.")
    print(json.dumps({"compare": "table4", "a": la, "b": lb, "policies": len(a), "mean_difference_pts": overall,
                      "largest_mean_shortfall_pts": shortfall_mean, "largest_pair_shortfall_pts": shortfall_pair,
                      "cells_clearly_more_than_2_pts_below": clearly_below}))


if __name__ == "__main__":
    main()
