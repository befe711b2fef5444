#!/bin/bash
# Issue 15's resume check: run SCENE uninterrupted, run it again and kill -9 every process of the
# stack once a checkpoint at step >= KILL_AT is committed, resume, and compare the two logs
# message by message.   benchmarks/resume_check.sh [SCENE] [EVERY] [KILL_AT] [OUT]
set -u
SCENE=${1:-heli-drop-calm}; EVERY=${2:-250}; KILL_AT=${3:-750}; OUT=${4:-/tmp/resume-check}
HERE=$(cd "$(dirname "$0")/.." && pwd); PY=$HERE/.venv/bin/python; D="$PY -m services.cli"
rm -rf "$OUT"; mkdir -p "$OUT"; cd "$HERE"
S="--set checkpoint.every_steps=$EVERY"
/usr/bin/time -f "uninterrupted wall %e s" $D run "$SCENE" $S --out "$OUT/a" > "$OUT/a.out" 2>&1; tail -1 "$OUT/a.out"
setsid $D run "$SCENE" $S --out "$OUT/b" > "$OUT/b.out" 2>&1 &
L=$!
while true; do
  f=$(ls "$OUT"/b/*/checkpoint/latest.json 2>/dev/null) && \
    s=$($PY -c "import json;print(json.load(open('$f'))['step'])") && [ "$s" -ge "$KILL_AT" ] && break
  kill -0 $L 2>/dev/null || { echo "the run ended before a checkpoint at step $KILL_AT"; exit 1; }
  sleep 0.2
done
RUN=$(ls -d "$OUT"/b/*/)
echo "committed checkpoint $s; kill -9 of every process"
kill -9 -- -$L
for p in $($PY -c "import json;print(' '.join(str(v) for v in json.load(open('$RUN/pids.json')).values()))"); do
  kill -9 $p 2>/dev/null
done
sleep 1; echo "service processes left: $(pgrep -f services.cosim.worker | wc -l)"
/usr/bin/time -f "resume wall %e s" $D resume "$RUN" > "$OUT/resume.out" 2>&1; tail -1 "$OUT/resume.out"
grep -h "checkpoint of step" "$RUN"/*.log | tail -3; du -sh "$RUN/checkpoint"
$PY - "$OUT/a" "$RUN" <<'PY'
import glob, sys
from services.logs.read import records
a, b = glob.glob(sys.argv[1] + "/*/")[0], sys.argv[2]
ra, rb = records(a)[0], records(b)[0]
for suf in sorted({r.topic.split("/", 2)[2] for r in ra if r.msg is not None}):
    A = [r for r in ra if r.topic.endswith(suf)]
    B = [r for r in rb if r.topic.endswith(suf)]
    for r in A + B:
        if hasattr(r.msg, "checkpoint"):
            r.msg.checkpoint = False
    same = [r.sequence for r in A] == [r.sequence for r in B] and all(
        x.msg.SerializeToString() == y.msg.SerializeToString() for x, y in zip(A, B))
    print(f"{suf:22s} {len(A):6d} {len(B):6d}  identical: {same}")
PY
