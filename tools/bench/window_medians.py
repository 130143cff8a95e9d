#!/usr/bin/env python3
"""The medians of one interleaved benchmark window, and ratios between them.

    python3 tools/bench/window_medians.py LINES --bench NAME [--ratio LABEL=NUM/DEN ...]

LINES holds one run per line, "<round> <name> <JSON>", where the JSON is a
bench's one line: its `env_steps_per_s`, or that of its only row (`beltgrasp
bench offpolicy --algos X`). Prints one JSON line: {"bench": NAME,
"median_env_steps_per_s": {name: median over the rounds}, LABEL: NUM / DEN, ...}.
"""
import argparse
import json
import statistics
import sys


def rate(report: dict) -> float:
    if "env_steps_per_s" in report:
        return report["env_steps_per_s"]
    rows = report.get("rows", [])
    if len(rows) != 1:
        raise ValueError(f"a report with no env_steps_per_s and {len(rows)} rows")
    return rows[0]["env_steps_per_s"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("lines")
    ap.add_argument("--bench", required=True)
    ap.add_argument("--ratio", action="append", default=[], metavar="LABEL=NUM/DEN")
    a = ap.parse_args()
    runs = {}
    with open(a.lines) as f:
        for n, line in enumerate(f, 1):
            try:
                _, name, js = line.split(" ", 2)
                runs.setdefault(name, []).append(rate(json.loads(js)))
            except (ValueError, KeyError) as e:
                sys.exit(f"window_medians: {a.lines} line {n}: {e}")
    m = {k: statistics.median(v) for k, v in runs.items()}
    out = {"bench": a.bench, "median_env_steps_per_s": m}
    for spec in a.ratio:
        label, _, frac = spec.partition("=")
        num, _, den = frac.partition("/")
        if num not in m or den not in m:
            sys.exit(f"window_medians: --ratio {spec}: no run named {num if num not in m else den}")
        out[label] = m[num] / m[den]
    print(json.dumps(out))


if __name__ == "__main__":
    main()
