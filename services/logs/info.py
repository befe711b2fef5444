"""`ditch info`: a log's channels, message counts, sim time span, run and scene; for a torn log
how far it got and what cut it."""
from .read import LogError, by_topic, last_step, scan


def info(path) -> str:
    """The summary text; raises LogError when the file holds no message at all."""
    sc = scan(path)
    recs, meta = sc.records, sc.metadata
    head = f"log       {path}"
    if not sc.complete:
        step, t = last_step(recs)
        head += (f"  (torn: {sc.lost}; read {len(recs)} complete messages"
                 + (f", up to step {step} at t = {t:.6g} s)" if step is not None else ")"))
    lines = [head]
    if "run_id" in meta:
        lines.append(f"run       {meta['run_id']}  commit {meta.get('git_commit', '?')[:12]}")
    scene = meta.get("scene", "")
    name = next((l.split("=", 1)[1].strip().strip('"') for l in scene.splitlines() if l.startswith("name")), "?")
    lines.append(f"scene     {name}")
    segs = getattr(sc, "segments", None)
    if segs:  # a resumed run: its files, read as one log
        lines.append(f"segments  {len(segs)} ({', '.join(p.path.name for p in segs)}; resumed at "
                     f"step {', '.join(str(k) for k in sc.resumed_at)})")
    steps = by_topic(recs, "/body/state")
    t = [r.msg.sim_time for r in steps] or [r.msg.sim_time for r in recs if hasattr(r.msg, "sim_time")]
    if t:
        lines.append(f"sim time  {min(t):.6g} .. {max(t):.6g} s")
    asked = [r.msg.frames for r in by_topic(recs, "/sph/progress") if getattr(r.msg, "frames", 0)]
    if asked:
        have = len(by_topic(recs, "/sph/particles"))
        lines.append(f"frames    {have} particle frames in the log of {asked[-1]} asked for"
                     + ("" if have >= asked[-1] else f"  ({asked[-1] - have} MISSING)"))
    lines.append(f"{'channel':<44} {'schema':<26} {'messages':>8}")
    counts = {(ch.topic, ""): 0 for ch in sc.channels.values()}
    for r in recs:
        counts.pop((r.topic, ""), None)
        counts.setdefault((r.topic, r.schema), 0)
        counts[(r.topic, r.schema)] += 1
    for (topic, schema), n in sorted(counts.items()):
        lines.append(f"{topic:<44} {schema or '-':<26} {n:>8}")
    if not recs:
        raise LogError("\n".join(lines + [f"{path}: no complete message in the file"]))
    return "\n".join(lines)
