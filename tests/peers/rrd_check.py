"""Independent reader of a tether .rrd (rerun-sdk's RrdReader, not tether's decoder).

Prints JSON: {"entities": [...], "final": {"<entity>": value at the largest sim_time}, "rows": {..}}
for the scalar entities named on the command line (default /pose/z).
"""
import json
import sys

from rerun.experimental import RrdReader


def main() -> None:
    path = sys.argv[1]
    wanted = sys.argv[2:] or ["/pose/z"]
    entities = set()
    last = {}
    rows = {}
    for chunk in RrdReader(path).stream():
        ent = str(chunk.entity_path)
        entities.add(ent)
        if ent not in wanted:
            continue
        rb = chunk.to_record_batch()
        if "sim_time" not in rb.schema.names or "Scalars:scalars" not in rb.schema.names:
            continue
        times = rb.column("sim_time").to_pylist()
        values = rb.column("Scalars:scalars").to_pylist()
        for t, v in zip(times, values):
            if v is None or t is None:
                continue
            rows[ent] = rows.get(ent, 0) + 1
            # sim_time is a duration: pyarrow gives a timedelta.
            key = t.total_seconds() if hasattr(t, "total_seconds") else float(t)
            if ent not in last or key >= last[ent][0]:
                last[ent] = (key, v[0])
    print(json.dumps({
        "entities": sorted(entities),
        "final": {k: v[1] for k, v in last.items()},
        "final_t": {k: v[0] for k, v in last.items()},
        "rows": rows,
    }))


if __name__ == "__main__":
    main()
