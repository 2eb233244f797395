#!/usr/bin/env python3
"""The soak's RSS curve as a markdown table: one row per --every-min minutes
of bench/soak/soak.py's rss.csv (the sample nearest each mark), with the
server process that was running then.

  python3 bench/soak/rss_curve.py OUT/rss.csv [--every-min 5]
"""
import argparse
import csv


def main():
    p = argparse.ArgumentParser()
    p.add_argument("csv")
    p.add_argument("--every-min", type=float, default=5)
    a = p.parse_args()
    rows = []
    with open(a.csv) as f:
        for r in csv.DictReader(f):
            rows.append((float(r["t_s"]), int(r["server_incarnation"]),
                         float(r["server_rss_mb"]) if r["server_rss_mb"] else None, float(r["workers_rss_mb"])))
    if not rows:
        raise SystemExit("no samples in " + a.csv)
    print("| minute | server process | server RSS (MB) | workers' RSS (MB) |")
    print("|---|---|---|---|")
    mark = 0.0
    end = rows[-1][0]
    while mark * 60 <= end + 1:
        t, inc, srv, w = min(rows, key=lambda r: abs(r[0] - mark * 60))
        print("| %.0f | %d | %s | %.0f |" % (t / 60, inc, "%.0f" % srv if srv is not None else "-", w))
        mark += a.every_min


if __name__ == "__main__":
    main()
