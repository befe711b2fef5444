"""`ditch info`: a log's channels, message counts, sim time span, run and scene."""
from .read import by_topic, metadata, records


def info(path) -> str:
    recs, complete = records(path)
    meta = metadata(path)
    lines = [f"log       {path}" + ("" if complete else "  (torn: no footer; read up to the cut)")]
    if "run_id" in meta:
        lines.append(f"run       {meta['run_id']}  commit {meta.get('git_commit', '?')[:12]}")
    scene = meta.get("scene", "")
    name = next((l.split("=", 1)[1].strip().strip('"') for l in scene.splitlines() if l.startswith("name")), "?")
    lines.append(f"scene     {name}")
    steps = by_topic(recs, "/body/state")
    t = [r.msg.sim_time for r in steps] or [r.msg.sim_time for r in recs if hasattr(r.msg, "sim_time")]
    if t:
        lines.append(f"sim time  {min(t):.6g} .. {max(t):.6g} s")
    lines.append(f"{'channel':<44} {'schema':<26} {'messages':>8}")
    counts = {}
    for r in recs:
        counts.setdefault((r.topic, r.schema), 0)
        counts[(r.topic, r.schema)] += 1
    for (topic, schema), n in sorted(counts.items()):
        lines.append(f"{topic:<44} {schema:<26} {n:>8}")
    return "\n".join(lines)
