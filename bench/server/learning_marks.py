#!/usr/bin/env python3
"""Training-object success (the learner's EMA of final-step success) at fixed
env-step marks, one row per run directory, for comparing learning per
environment step between runs (e.g. the two schedules, two seeds each).

Usage: learning_marks.py RUN_DIR [RUN_DIR ...] [--marks 25000,50000,100000]
A run's value at a mark is the last iteration row at or before it ("-" when
the run did not reach it); "peak" is the best EMA of the run.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from summarize_metrics import load  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dirs", nargs="+")
    ap.add_argument("--marks", default="25000,50000,75000,100000,125000")
    a = ap.parse_args()
    marks = [int(m) for m in a.marks.split(",")]
    head = ["run", "schedule", "env steps"] + [f"EMA @ {m // 1000} k" for m in marks] + ["peak", "wall s"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for d in a.run_dirs:
        try:
            rows = load(d)
        except SystemExit as e:
            print(f"| {os.path.basename(d.rstrip('/'))} | {e} |")
            continue
        cells = [os.path.basename(d.rstrip("/")), str(rows[0].get("schedule", "?")), f"{rows[-1].get('env_steps', 0):,}"]
        for m in marks:
            before = [r for r in rows if r.get("env_steps", 0) <= m]
            reached = rows[-1].get("env_steps", 0) >= m
            cells.append(f"{before[-1].get('mean_success_train', 0.0):.3f}" if before and reached else "-")
        cells.append(f"{max(r.get('mean_success_train', 0.0) for r in rows):.3f}")
        cells.append(f"{rows[-1].get('wall_seconds', 0.0):.0f}")
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
