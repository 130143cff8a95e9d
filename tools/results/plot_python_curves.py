#!/usr/bin/env python3
"""Stage 1 learning curves of the Python learners beside beltgrasp's own PPO.

    python3 tools/results/plot_python_curves.py results/python/curves.png \
        --beltgrasp results/fig14/fig14.csv \
        --curve "SB3 PPO, seed 0=results/python/sb3_ppo-seed0.csv" \
        --curve "RLlib PPO, 2 env runners, seed 0=results/python/rllib_ppo-2runners-seed0.csv"

Each --curve is a CSV of examples/sb3_ppo.py's or examples/rllib_ppo.py's --curve
(env_steps, wall_s, success rate of the last 100 episodes); --beltgrasp is a
`reproduce fig14` CSV, whose PPO runs are drawn one line per seed. `--panel COLUMN`
(repeatable) draws one panel per named column of the curves' CSVs side by side
(e.g. examples/rllib_ppo.py's final_distance_m_last_100) instead of the success
rate alone; a curve without that column is left out of that panel.
"""
import argparse
import csv
import itertools

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402


PALETTE = ["tab:green", "tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out")
    p.add_argument("--beltgrasp", help="a reproduce fig14 CSV")
    p.add_argument("--curve", action="append", default=[], help="LABEL=CSV")
    p.add_argument("--panel", action="append", default=[], help="a column of the curves' CSVs: one panel each")
    p.add_argument("--title", default="Stage 1 (soda can, 0.05 m/s): beltgrasp's PPO, SB3 and RLlib on beltgrasp's env")
    a = p.parse_args()
    panels = a.panel or [None]  # None: each CSV's third column, the success rate
    curves = []
    for spec in a.curve:
        label, path = spec.rsplit("=", 1)
        with open(path) as f:
            curves.append((label, list(csv.DictReader(f))))
    fig, axes = plt.subplots(1, len(panels), figsize=(8 * len(panels) ** 0.5, 4.5), dpi=110, squeeze=False)
    for ax, column in zip(axes[0], panels):
        if a.beltgrasp and column is None:
            runs = {}
            with open(a.beltgrasp) as f:
                for row in csv.DictReader(f):
                    if row["kind"] == "run" and row["arm"] == "ppo" and row["axis"] == "env_steps":
                        runs.setdefault(row["seed"], []).append((float(row["x"]), float(row["mean"])))
            for seed, pts in sorted(runs.items()):
                ax.plot(*zip(*pts), color="tab:blue", lw=1.2, alpha=0.8,
                        label="beltgrasp train (PPO), seeds " + ", ".join(sorted(runs)) if seed == min(runs) else None)
        for (label, rows), color in zip(curves, itertools.cycle(PALETTE)):
            key = column or (list(rows[0])[2] if rows else None)
            pts = [(float(r["env_steps"]), float(r[key])) for r in rows if r.get(key, "") != ""]
            if pts:
                ax.plot(*zip(*pts), lw=1.6, color=color, label=label)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda x, _: f"{x / 1000:.0f}k"))
        ax.set_ylabel(column or "training success rate")
        if column is None or column.endswith("_rate_last_100"):
            ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    fig.suptitle(a.title, fontsize=10)
    fig.tight_layout()
    fig.savefig(a.out + ".tmp.png")
    __import__("os").replace(a.out + ".tmp.png", a.out)


if __name__ == "__main__":
    main()
