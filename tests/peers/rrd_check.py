"""Independent reader of a tether .rrd (rerun-sdk's RrdReader, not tether's decoder).

Prints JSON: {"entities": [...], "final": {"<spec>": value at the largest sim_time}, "rows": {..}}
for the scalar series named on the command line as ENTITY or ENTITY#K (instance K of a
multi-instance Scalars entity, e.g. /pose/position#2 for z; default /pose/position#2).
"""
import json
import sys

from rerun.experimental import RrdReader


def main() -> None:
    path = sys.argv[1]
    specs = sys.argv[2:] or ["/pose/position#2"]
    wanted = {}
    for spec in specs:
        ent, _, k = spec.partition("#")
        wanted.setdefault(ent, []).append((spec, int(k or 0)))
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
            # sim_time is a duration: pyarrow gives a timedelta.
            key = t.total_seconds() if hasattr(t, "total_seconds") else float(t)
            for spec, k in wanted[ent]:
                if k >= len(v):
                    continue
                rows[spec] = rows.get(spec, 0) + 1
                if spec not in last or key >= last[spec][0]:
                    last[spec] = (key, v[k])
    print(json.dumps({
        "entities": sorted(entities),
        "final": {k: v[1] for k, v in last.items()},
        "final_t": {k: v[0] for k, v in last.items()},
        "rows": rows,
    }))


if __name__ == "__main__":
    main()
