"""Reads an ingest + regions output with DuckDB, a client no one here wrote, and checks it.

Usage: python3 check_ingest.py OUT   (prints one line per check; exits non-zero on a failure)
"""
import json
import sys

import duckdb

out = sys.argv[1]
manifest = json.load(open(f"{out}/manifest.json"))
con = duckdb.connect()

for table in ["maps", "lanes", "drivable_areas", "crosswalks", "scenes", "errors", "regions"]:
    rows = con.execute(f"select count(*) from read_parquet('{out}/{table}/*.parquet')").fetchone()[0]
    expected = manifest["tables"][table]["rows"]
    assert rows == expected, f"{table}: duckdb counts {rows} rows, the manifest says {expected}"
    print(f"{table}: {rows} rows")

# Nested list columns: polylines are lists of fixed-size [x, y] lists.
n_points, first_x = con.execute(
    f"""select sum(len(centerline)), min(centerline[1][1])
        from read_parquet('{out}/lanes/*.parquet') where map_id like 'av2:%'"""
).fetchone()
assert n_points > 1000 and first_x is not None, (n_points, first_x)
print(f"av2 centerline points: {n_points}")

# Every track of a scene has one value per step.
bad = con.execute(
    f"""select count(*) from (
          select num_steps, unnest(tracks) as t from read_parquet('{out}/scenes/*.parquet'))
        where len(t.x) != num_steps or len(t.valid) != num_steps"""
).fetchone()[0]
assert bad == 0, f"{bad} tracks have per-step lists of the wrong length"
vehicles = con.execute(
    f"""select count(*) from (select unnest(tracks) as t from read_parquet('{out}/scenes/*.parquet'))
        where t.object_type = 'VEHICLE'"""
).fetchone()[0]
print(f"vehicle tracks: {vehicles}")

# Regions: the vector lists and their lane ids run in parallel.
mismatch = con.execute(
    f"""select count(*) from read_parquet('{out}/regions/*.parquet')
        where len(lane_vectors) != len(lane_vector_lane_ids) or len(lane_vectors) != num_lane_vectors
           or num_lane_vectors > 384"""
).fetchone()[0]
assert mismatch == 0, mismatch
print("regions: vector lists consistent")

# Schema version and table name travel in the Parquet key-value metadata.
meta = dict(
    (k.decode(), v.decode())
    for k, v in con.execute(
        f"select key, value from parquet_kv_metadata('{out}/lanes/part-ingest.parquet')"
    ).fetchall()
)
assert meta["collisiongen.table"] == "lanes" and meta["collisiongen.schema_version"] == "5", meta
print("metadata:", meta["collisiongen.table"], meta["collisiongen.schema_version"])
print("ok")
