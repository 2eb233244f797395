#!/usr/bin/env python3
"""Episode diagnostics of training runs side by side (not a test).

    python3 bench/server/episode_table.py RUN_DIR... [--windows N | --every K]
                                          [--from ITERATION] [--markdown] [--losses]

For each run (RUN_DIR/metrics.jsonl; with --from, only the rows after that
iteration), the rows split into N windows of equal iteration count (or
windows of K iterations); per window, weighted by episodes: the env steps at
its end, the training success EMA, episodes that began from the method's
reset and their shares successful at some / the final step, grasping, moving
the part; episodes that began from a demonstration state
(sim.reset.demo_start_share) and their share successful at the final step.
With --losses, also the median and maximum of the window's value loss (in
units of the returns' std^2 when the run has actor_critic.value_norm), the
median lr after the KL rule and the returns' std at the window's end.
"""
import argparse
import json
import os
import statistics
import sys


def load(run):
    path = os.path.join(run, "metrics.jsonl")
    try:
        with open(path) as f:
            return [json.loads(line) for line in f if line.strip()]
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{path}: {e}")


def window(rows):
    eps = sum(r.get("episodes", 0) for r in rows)
    demo = sum(r.get("demo_episodes", 0) for r in rows)

    def share(key, n_key, n):
        return sum(r.get(key, 0.0) * r.get(n_key, 0) for r in rows) / n if n else float("nan")

    return {
        "env_steps": rows[-1].get("env_steps", 0),
        "success_ema": rows[-1].get("mean_success_train", 0.0),
        "episodes": eps,
        "success_any": share("episode_success_any", "episodes", eps),
        "success_final": share("episode_success_final", "episodes", eps),
        "grasp": share("episode_grasp", "episodes", eps),
        "moved": share("episode_moved", "episodes", eps),
        "demo_episodes": demo,
        "demo_held": share("demo_episode_success_final", "demo_episodes", demo),
        "vloss_med": statistics.median(r.get("value_loss", 0.0) for r in rows),
        "vloss_max": max(r.get("value_loss", 0.0) for r in rows),
        "lr_med": statistics.median(r.get("lr", 0.0) for r in rows),
        "ret_std": rows[-1].get("value_norm_std", 1.0),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--every", type=int, default=0, help="windows of this many iterations instead of --windows")
    ap.add_argument("--from", dest="start", type=int, default=0, help="only rows after this iteration")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--losses", action="store_true", help="value loss median / max, lr median, returns' std")
    a = ap.parse_args()
    cols = ["env_steps", "success_ema", "episodes", "success_any", "success_final", "grasp", "moved",
            "demo_episodes", "demo_held"]
    if a.losses:
        cols += ["vloss_med", "vloss_max", "lr_med", "ret_std"]
    if a.markdown:
        print("| run | " + " | ".join(cols) + " |")
        print("|---" * (len(cols) + 1) + "|")
    for run in a.runs:
        rows = [r for r in load(run) if r.get("iteration", 0) > a.start]
        if not rows:
            sys.exit(f"{run}: no rows")
        n = a.every if a.every > 0 else max(1, len(rows) // a.windows)
        for k in range(0, len(rows) - n + 1, n):
            w = window(rows[k:k + n])
            cells = [(f"{w[c]:.2e}" if c == "lr_med" else f"{w[c]:.3f}") if isinstance(w[c], float) else str(w[c])
                     for c in cols]
            if a.markdown:
                print(f"| {os.path.basename(run.rstrip('/'))} | " + " | ".join(cells) + " |")
            else:
                print(os.path.basename(run.rstrip('/')), *cells)


if __name__ == "__main__":
    main()
