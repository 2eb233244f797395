#!/usr/bin/env python3
"""Learning curves of an experiment directory as a markdown table (not a test).

    python3 bench/eval/learning_curves.py EXPERIMENT_DIR [--every 80]

For every METHOD/TASK/s<seed>/train/metrics.jsonl under EXPERIMENT_DIR (a
row per seed; METHOD/TASK/train of the layout before seeds too): the
training-object success EMA (final step of each episode, stochastic actions)
every N iterations, the first iteration and env-step count at which it
reached 0.1 and 0.25, its maximum, and the share of episodes that succeeded
at the final step / at some step over the last 10 % of iterations. A
multi-task run (METHOD/all_tasks[/s<seed>]) gets a row per task from its
mean_success_by_task besides its overall row.
"""
import argparse
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
from summarize_metrics import load  # noqa: E402  (one metrics.jsonl reader)


def first_reaching(rows, level):
    for r in rows:
        if r.get("mean_success_train", 0.0) >= level:
            return f"{r['iteration']} ({r['env_steps'] / 1000:.0f} k)"
    return "—"


def episode_share(rows, key):
    n = sum(r.get("episodes", 0) for r in rows)
    s = sum(r.get(key, 0.0) * r.get("episodes", 0) for r in rows)
    return s / n if n else float("nan"), n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--every", type=int, default=80)
    a = ap.parse_args()
    if not os.path.isdir(a.dir):
        sys.exit(f"{a.dir}: not a directory")
    runs = []
    for method in sorted(os.listdir(a.dir)):
        mdir = os.path.join(a.dir, method)
        if not os.path.isdir(mdir):
            continue
        for task in sorted(os.listdir(mdir)):
            tdir = os.path.join(mdir, task)
            if not os.path.isdir(tdir):
                continue
            # TASK/s<seed>/train (one row per seed), or the layout before seeds, TASK/train.
            seeds = sorted((int(d[1:]), d) for d in os.listdir(tdir)
                           if d[:1] == "s" and d[1:].isdigit() and os.path.isdir(os.path.join(tdir, d)))
            for label, train_dir in [(task, os.path.join(tdir, "train"))] + [
                    (f"{task} s{k}", os.path.join(tdir, d, "train")) for k, d in seeds]:
                if os.path.exists(os.path.join(train_dir, "metrics.jsonl")):
                    runs.append((method, label, load(train_dir)))
    if not runs:
        sys.exit(f"{a.dir}: no METHOD/TASK/s<seed>/train/metrics.jsonl (or METHOD/TASK/train)")
    last_it = max(r[-1]["iteration"] for _, _, r in runs if r)
    marks = list(range(a.every, last_it + 1, a.every))
    head = ["method", "task"] + [f"EMA @{m}" for m in marks] + [
        "max EMA", "EMA ≥ 0.1 at it (steps)", "≥ 0.25 at", "last 10 %: final / any step (episodes)"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    # A multi-task run also gets one row per task from mean_success_by_task
    # (its episode shares are over all tasks, so those rows leave them out).
    expanded = []
    for method, task, rows in runs:
        expanded.append((method, task, rows, True))
        for t in (rows[-1].get("mean_success_by_task", {}) if rows else {}):
            per = [dict(r, mean_success_train=r.get("mean_success_by_task", {}).get(t, 0.0)) for r in rows]
            expanded.append((method, f"{task}: {t}", per, False))
    for method, task, rows, shares in expanded:
        by_it = {r["iteration"]: r for r in rows}
        cells = [method, task]
        for m in marks:
            r = by_it.get(m)
            cells.append(f"{r['mean_success_train']:.2f}" if r else "—")
        cells.append(f"{max(r.get('mean_success_train', 0.0) for r in rows):.2f}")
        cells.append(first_reaching(rows, 0.1))
        cells.append(first_reaching(rows, 0.25))
        tail = rows[int(len(rows) * 0.9):]
        f, n = episode_share(tail, "episode_success_final")
        y, _ = episode_share(tail, "episode_success_any")
        cells.append(f"{f:.2f} / {y:.2f} ({n})" if shares else "(all tasks: row above)")
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
