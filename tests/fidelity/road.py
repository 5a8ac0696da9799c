#!/usr/bin/env python3
"""Where D_C's collisions happen against the road their prompt asked for.

For every kept collision scenario of a `collisiongen run` output OUT, the striker's first
contact (step1_measures: the contact point in the ego's frame at the first collision step) is
put in the map frame with the ego's pose at that step, and tested against the polygons of the
map's junction lanes (lanes.is_intersection; a lane's polygon is its left boundary and its
right boundary reversed). The road the prompt asked for is the one its z says (the summary
ends "at an intersection" or "on open road").

A prompt on the open road should meet the ego outside every junction; one at an intersection
mostly inside or at its mouth (a rear impact while queueing before the stop line is outside).

    python3 tests/fidelity/road.py OUT        # prints JSON (needs duckdb, numpy)

Independent of the Rust code: it reads the Parquet tables only.
"""

import collections
import json
import sys

import duckdb
import numpy as np


def junction_polygons(con, out, map_id):
    rows = con.execute(
        f"select left_boundary, right_boundary from read_parquet('{out}/lanes/**/*.parquet') "
        "where map_id = ? and is_intersection",
        [map_id],
    ).fetchall()
    polygons = []
    for left, right in rows:
        ring = np.array(list(left) + list(right)[::-1], dtype=float)
        if len(ring) >= 3:
            polygons.append((ring.min(axis=0), ring.max(axis=0), ring))
    return polygons


def inside(ring, x, y):
    """Even-odd ray casting (a point on an edge may go either way: it is measure zero)."""
    xs, ys = ring[:, 0], ring[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    crosses = (ys > y) != (yn > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        at_x = xs + (y - ys) * (xn - xs) / (yn - ys)
    return bool(np.count_nonzero(crosses & (x < at_x)) % 2)


def main(out):
    con = duckdb.connect()
    rows = con.execute(f"""
        select c.prompt_set, c.map_id, c.z_text, m.contact_x_m, m.contact_y_m,
               c.tracks[1].x[m.first_collision_step + 1], c.tracks[1].y[m.first_collision_step + 1],
               c.tracks[1].heading[m.first_collision_step + 1]
        from read_parquet('{out}/candidates/**/*.parquet') c
        join read_parquet('{out}/datasets/**/*.parquet') d using (scenario_id)
        join read_parquet('{out}/step1_measures/**/*.parquet') m
          on m.scenario_id = c.scenario_id and m.agent_index = c.striker_index
        where d.dataset = 'collision' and m.contact_x_m is not null""").fetchall()
    polygons = {}
    counts = collections.defaultdict(lambda: [0, 0])
    for prompt_set, map_id, z_text, cx, cy, ego_x, ego_y, ego_heading in rows:
        if map_id not in polygons:
            polygons[map_id] = junction_polygons(con, out, map_id)
        cos, sin = np.cos(ego_heading), np.sin(ego_heading)
        x, y = ego_x + cos * cx - sin * cy, ego_y + sin * cx + cos * cy
        in_junction = any(
            lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and inside(ring, x, y) for lo, hi, ring in polygons[map_id]
        )
        road = "open_road" if z_text.split("\n", 1)[0].endswith("on open road") else "intersection"
        for key in ((prompt_set, road), ("all", road)):
            counts[key][0] += 1
            counts[key][1] += in_junction
    report = {
        f"{prompt_set}/{road}": {"kept": kept, "contact_in_a_junction": hit, "share": round(hit / kept, 3)}
        for (prompt_set, road), (kept, hit) in sorted(counts.items())
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: road.py OUT  (the output location of a `collisiongen run`)")
    main(sys.argv[1])
