# The independent D_C check the maintainers measure runs with, copied from their shared tools
# unchanged below this header: it reads only a run's Parquet tables, none of this repository's code.
# Needs duckdb and numpy: `pip install duckdb numpy`. Usage: python3 tests/fidelity/fidelity.py OUT
"""Independent checks of a collisiongen run's collision dataset (D_C), computed from its Parquet
tables with our own geometry: where the striker really touches the ego, whether that is the side
the prompt asked for, how often background agents overlap each other, and how often PDM-Closed is
at fault. Usage: python3 fidelity.py OUT  -> prints JSON."""
import glob, json, math, re, sys
import duckdb, numpy as np

out = sys.argv[1]
pq = lambda t: sorted(glob.glob(f"{out}/{t}/**/*.parquet", recursive=True))
members = {r[0] for r in duckdb.sql(f"select scenario_id from read_parquet({pq('datasets')!r}) where dataset='collision'").fetchall()}
rows = duckdb.sql(f"select scenario_id, intended_side, striker_index, tracks, z_text from read_parquet({pq('candidates')!r}, union_by_name=true)").fetchall()

def corners(x, y, h, l, w):
    c, s = math.cos(h), math.sin(h)
    return np.array([[x + c*dx - s*dy, y + s*dx + c*dy] for dx, dy in ((l/2, w/2), (l/2, -w/2), (-l/2, -w/2), (-l/2, w/2))])

def overlap(a, b):
    for poly in (a, b):
        for i in range(4):
            e = poly[(i+1) % 4] - poly[i]; n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True

def box(t, k):
    return corners(t["x"][k], t["y"][k], t["heading"][k], t["length_m"], t["width_m"])

def valid(t, k):
    return k < len(t["x"]) and (t["valid"] is None or t["valid"][k])

def side_of(ego, st, k):
    dx, dy = st["x"][k] - ego["x"][k], st["y"][k] - ego["y"][k]
    h = ego["heading"][k]
    fx, fy = math.cos(h)*dx + math.sin(h)*dy, -math.sin(h)*dx + math.cos(h)*dy
    a = math.degrees(math.atan2(fy, fx))
    return "front" if abs(a) <= 45 else "rear" if abs(a) >= 135 else "left" if a > 0 else "right"

n = 0; by_side = {}; actual = {}; bg_scen = bg_over = 0; no_contact = 0
zfield = {"quadrant": [0, 0], "direction": [0, 0], "speed_bin": [0, 0]}

def z_rows(text):
    return {int(m.group(1)): [int(v) for v in m.group(2).split(",")]
            for m in re.finditer(r"V(\d+)'?\s*:\s*\[([-\d,\s]+)\]", text or "")}

def first_frame(ego, st):
    k = next((k for k in range(len(st["x"])) if valid(st, k) and valid(ego, k)), 0)
    h = ego["heading"][k]; dx, dy = st["x"][k] - ego["x"][k], st["y"][k] - ego["y"][k]
    fx, fy = math.cos(h)*dx + math.sin(h)*dy, -math.sin(h)*dx + math.cos(h)*dy
    # a vehicle within 1 m of the ego's axis sits on the boundary of two quadrants: either counts
    quadrant = {q for q, (front, left) in enumerate(((True, True), (False, True), (False, False), (True, False)))
                if (fx >= 0) == front and (abs(fy) < 1.0 or (fy >= 0) == left)}
    phi = math.degrees(math.atan2(math.sin(st["heading"][k] - h), math.cos(st["heading"][k] - h)))
    direction = 0 if abs(phi) < 45 else 1 if abs(phi) > 135 else 2 if phi > 0 else 3
    speed = math.hypot(st["vx"][k], st["vy"][k]) if st["vx"] is not None else 0.0
    return quadrant, direction, min(int(speed / 2.5), 19)
for sid, intended, si, tracks, z_text in rows:
    if sid not in members: continue
    n += 1
    ego = next((t for t in tracks if t["object_type"] == "EGO"), tracks[0]); st = tracks[si]
    steps = len(ego["x"]); hit = None
    for k in range(steps):
        if valid(ego, k) and valid(st, k) and overlap(box(ego, k), box(st, k)):
            hit = k; break
    side = side_of(ego, st, hit) if hit is not None else "none"
    zr = z_rows(z_text).get(si + 1)
    if zr and len(zr) >= 4:
        q, d, sp = first_frame(ego, st)
        for name, got, want in (("quadrant", q, zr[0]), ("direction", d, zr[2]), ("speed_bin", sp, zr[3])):
            zfield[name][0] += (want in got) if isinstance(got, set) else got == want; zfield[name][1] += 1
    if hit is None: no_contact += 1
    actual[side] = actual.get(side, 0) + 1
    key = (intended or "none").lower().replace("-", "_").replace(" ", "_")
    parts = {{"l": "left", "r": "right", "f": "front", "b": "rear"}.get(x, x) for x in key.split("_")}
    ok = by_side.setdefault(key, [0, 0]); ok[0] += side in parts; ok[1] += 1
    others = [t for j, t in enumerate(tracks) if t is not ego and j != si and t["object_type"] != "EGO"]
    if len(others) >= 1:
        bg_scen += 1; found = False
        pool = others + [st]
        for k in range(steps):
            for i in range(len(pool)):
                for j in range(i+1, len(pool)):
                    if i < len(others) and valid(pool[i], k) and valid(pool[j], k) and overlap(box(pool[i], k), box(pool[j], k)):
                        found = True; break
                if found: break
            if found: break
        bg_over += found
pc = duckdb.sql(f"select avg(s.pdm_closed_no_at_fault_collisions), avg(s.pdm_closed_score) from read_parquet({pq('pdm_scores')!r}) s join read_parquet({pq('datasets')!r}) d using (scenario_id) where d.dataset='collision'").fetchall()[0]
res = {"d_c": n, "no_contact": no_contact,
       "actual_side_share": {k: round(v / max(n, 1), 3) for k, v in sorted(actual.items())},
       "intended_side_agreement": {k: [v[0], v[1], round(v[0] / max(v[1], 1), 3)] for k, v in sorted(by_side.items())},
       "background_overlap_rate": round(bg_over / max(bg_scen, 1), 3), "scenarios_with_background": bg_scen,
       "pdm_closed_nc": round(pc[0] or 0, 3), "pdm_closed_score": round(pc[1] or 0, 3),
       "striker_z_agreement": {k: round(v[0] / max(v[1], 1), 3) for k, v in zfield.items()}, "striker_z_checked": zfield["quadrant"][1]}
print(json.dumps(res))
