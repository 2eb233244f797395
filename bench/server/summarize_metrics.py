#!/usr/bin/env python3
"""Summarise a run's metrics.jsonl (one JSON object per training iteration,
written by e2eaff-server) into the figures docs/PERFORMANCE_server.md reports:
throughput, inference batch latency, where the wall time went, and how the
training-object success rate moved.

Usage: summarize_metrics.py RUN_DIR [--skip N] [--markdown]
       summarize_metrics.py --compare RUN_DIR [RUN_DIR ...] [--skip N]
  --skip N    ignore the first N iterations (start-up, first assignment); 3
  --compare   one row per run: schedule, median env steps/s, the ratio to the
              mean of the sync runs, core-seconds per 1,000 env steps (physics,
              inference, PPO, CP, rest of the server, idle) and busy share
"""
import argparse
import json
import os
import statistics
import sys


def load(run_dir):
    path = os.path.join(run_dir, "metrics.jsonl")
    rows = []
    with open(path) as f:
        for n, line in enumerate(f, 1):
            line = line.strip()
            if not line:
                continue
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                sys.exit(f"{path}:{n}: not JSON: {e}")
    if not rows:
        sys.exit(f"{path}: no iterations recorded")
    return rows


def median(rows, key):
    # Rows whose window held no new step (possible under the overlapped
    # schedule, docs/TRAINING.md) say nothing about rates or shares.
    rows = [r for r in rows if "core_seconds_per_1k_steps" in r] or rows
    vals = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
    return statistics.median(vals) if vals else float("nan")


def total(rows, key):
    return sum(r.get(key, 0.0) or 0.0 for r in rows)


CORE_PARTS = ("physics", "inference", "ppo", "cp", "server_other", "idle")


def core_seconds(rows):
    """Median over iterations of each part's core-seconds per 1,000 env steps."""
    parts = {}
    for k in CORE_PARTS:
        vals = [r["core_seconds_per_1k_steps"][k] for r in rows
                if isinstance(r.get("core_seconds_per_1k_steps"), dict) and k in r["core_seconds_per_1k_steps"]]
        parts[k] = statistics.median(vals) if vals else float("nan")
    return parts


def compare(run_dirs, skip):
    runs = []
    for d in run_dirs:
        rows = load(d)
        rows = rows[skip:] or rows
        runs.append((d, rows))
    sync_rates = [median(rows, "env_steps_per_s") for _, rows in runs if rows[0].get("schedule") == "sync"]
    base = statistics.mean(sync_rates) if sync_rates else float("nan")
    head = ["run", "schedule", "env steps/s", "x sync"] + [f"cs {k}" for k in CORE_PARTS] + ["busy", "lag"]
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for d, rows in runs:
        rate = median(rows, "env_steps_per_s")
        cs = core_seconds(rows)
        cells = [os.path.basename(d.rstrip("/")), str(rows[0].get("schedule", "?")), f"{rate:.0f}",
                 f"{rate / base:.2f}" if base == base and base > 0 else "-"]
        cells += [f"{cs[k]:.3f}" for k in CORE_PARTS]
        cells += [f"{100 * median(rows, 'busy_share'):.0f} %", f"{median(rows, 'policy_lag_mean'):.2f}"]
        print("| " + " | ".join(cells) + " |")
    print("cs = core-seconds per 1,000 env steps (median over iterations); busy = CPU time of the server and "
          "workers over cores x wall time; lag = mean policy lag of the samples trained")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", nargs="?")
    ap.add_argument("--skip", type=int, default=3)
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--compare", nargs="+", metavar="RUN_DIR")
    a = ap.parse_args()
    if a.compare:
        compare(a.compare, a.skip)
        return
    if not a.run_dir:
        ap.error("give RUN_DIR or --compare RUN_DIR ...")
    all_rows = load(a.run_dir)
    rows = all_rows[a.skip:] or all_rows
    wall = total(rows, "iteration_seconds")
    workers = median(rows, "workers")
    phys_worker_s = total(rows, "worker_physics_seconds") / max(1.0, workers)
    figures = [
        ("iterations (counted / recorded)", f"{len(rows)} / {len(all_rows)}"),
        ("env steps at the end", f"{all_rows[-1].get('env_steps', 0):,}"),
        ("wall seconds (counted iterations)", f"{wall:.1f}"),
        ("workers (median)", f"{workers:g}"),
        ("env steps/s (median over iterations)", f"{median(rows, 'env_steps_per_s'):.0f}"),
        ("iteration wall time (median)", f"{median(rows, 'iteration_seconds'):.3f} s"),
        ("inference calls per iteration (median)", f"{median(rows, 'inference_calls'):.0f}"),
        ("inference batch size (mean of iteration means)",
         f"{statistics.mean(r.get('inference_batch_mean', 0) for r in rows):.1f} envs"),
        ("inference batch latency p50 (median over iterations)",
         f"{median(rows, 'inference_latency_p50_ms'):.1f} ms"),
        ("inference batch latency p99 (median over iterations)",
         f"{median(rows, 'inference_latency_p99_ms'):.1f} ms"),
        ("share of wall time: central inference", f"{100 * total(rows, 'inference_seconds') / wall:.1f} %"),
        ("share of wall time: PPO update", f"{100 * total(rows, 'ppo_seconds') / wall:.1f} %"),
        ("share of wall time: CP update + map refresh",
         f"{100 * (total(rows, 'cp_seconds') + total(rows, 'map_seconds')) / wall:.1f} %"),
        ("share of wall time: physics (per worker, busy fraction)", f"{100 * phys_worker_s / wall:.1f} %"),
    ]
    succ = [(r.get("wall_seconds", 0.0), r.get("env_steps", 0), r.get("mean_success_train", 0.0)) for r in all_rows]
    first = succ[0][2]
    best = max(succ, key=lambda s: s[2])
    figures.append(("training-object success (EMA): first / best / last",
                    f"{first:.3f} / {best[2]:.3f} (at {best[0]:.0f} s, {best[1]:,} steps) / {succ[-1][2]:.3f}"))
    for thr in (0.1, 0.25, 0.5):
        hit = next((s for s in succ if s[2] >= thr), None)
        if hit:
            figures.append((f"success first >= {thr}", f"{hit[0]:.0f} s, {hit[1]:,} env steps"))
    if a.markdown:
        print("| figure | value |\n|---|---|")
        for k, v in figures:
            print(f"| {k} | {v} |")
    else:
        width = max(len(k) for k, _ in figures)
        for k, v in figures:
            print(f"{k:<{width}}  {v}")


if __name__ == "__main__":
    main()
