#!/usr/bin/env python3
"""How close a trained CP's map peaks to each object's handle (not a test).

    python3 bench/server/map_handle_check.py MAPS.json [--catalogue runs/catalogue] [--top 10] [--within 0.1]

MAPS.json: the maps_<split>.json an evaluation writes into its run directory
(`e2eaffctl eval ... --run-dir DIR`). Per object with a handle: the distance
(m, in the y-z plane of the object frame, the front face's plane) from the
mean of the `--top` highest-scored points to the handle's centre as the
catalogue generator recorded it (e2eaff_object.json, parameters.parts[0].handle
center_y_m / center_z_m); then how many lie within `--within` metres.
A rough check of "the map shows the handle region": it ignores the depth
axis and the handle's extent.
"""
import argparse
import json
import math
import os
import sys


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("maps")
    ap.add_argument("--catalogue", default="runs/catalogue")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--within", type=float, default=0.1)
    a = ap.parse_args()
    try:
        with open(a.maps) as f:
            maps = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        sys.exit(f"{a.maps}: {e}")
    near = n = 0
    for o in maps.get("objects", []):
        xyz, scores = o["points"], o["scores"]
        pts = [xyz[i:i + 3] for i in range(0, len(xyz), 3)]
        meta = os.path.join(a.catalogue, "objects", o["object_id"], "e2eaff_object.json")
        try:
            with open(meta) as f:
                parts = json.load(f)["parameters"]["parts"]
        except (OSError, KeyError, json.JSONDecodeError) as e:
            sys.exit(f"{meta}: {e}")
        handle = parts[0].get("handle", {}) if parts else {}
        if not handle or handle.get("kind") == "none":
            continue
        top = sorted(range(len(scores)), key=lambda i: -scores[i])[:a.top]
        y = sum(pts[i][1] for i in top) / len(top)
        z = sum(pts[i][2] for i in top) / len(top)
        d = math.hypot(y - handle["center_y_m"], z - handle["center_z_m"])
        n += 1
        near += d < a.within
        print(f"{o['object_id']:24s} {handle['kind']:15s} {d:.3f} m")
    print(f"{near} of {n} objects with a handle: the top-{a.top} mean within {a.within} m of the handle centre")


if __name__ == "__main__":
    main()
