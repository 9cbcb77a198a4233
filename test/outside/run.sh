#!/usr/bin/env bash
# Recordings made as an outsider would make them: scenarios written outside config/ with an effect hidden
# in `overrides`, run by `gmrt up` as processes, then diagnosed with the nominal config. Not part of the
# suite (about 2 min); prints one line per recording: hidden effect -> verdict and fitted values.
#   source setup.bash && test/outside/run.sh [OUT_DIR]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-$root/out/outside}
rm -rf "$out" && mkdir -p "$out"
cd "$root"
for f in "$here"/*.yaml; do
  n=$(basename "$f" .yaml)
  storage=mcap; [ "$n" = vs_null ] && storage=sqlite3
  gmrt up "$f" --fast --storage "$storage" --record "$out/$n" > "$out/$n.up.log" 2>&1
  t0=$(date +%s.%N)
  gmrt doctor "$out/$n" --model config/azimuth.yaml --out "$out/$n.doctor" --quiet > "$out/$n.doctor.log" 2>&1
  t1=$(date +%s.%N)
  python - "$f" "$out/$n.doctor/diagnosis.json" "$t0" "$t1" <<'PY'
import json, sys
from gmrt_common.yamlio import safe_load
sc = safe_load(open(sys.argv[1]))
d = json.load(open(sys.argv[2]))
h = d['hypotheses'][0] if d['verdict'] != 'none' else {}
hidden = sc.get('overrides') or 'nothing'
print(f"{sc['name']:20s} hidden {hidden} -> {d['verdict']} {h.get('params', '')}  ({float(sys.argv[4]) - float(sys.argv[3]):.1f} s)")
PY
done
