#!/usr/bin/env bash
# `lane-embedder maze` (the paper's Table 2 and Fig. 9, docs/EMBEDDER.md) runs end to end on a
# small setting: one JSON line per model seed with finite latent and pixel ratios, the pixel
# ratio of the fixed states a, b, c (no model: 1.03, EMBEDDER.md), the summary line, and a PNG.
# Whether the latent ratio beats the pixels' is checked at a trained size by lane_point_maze_test.
set -uo pipefail
bin=${LANE_BIN:?}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/lane-embedder" maze --interactions 400 --steps 150 --seeds 2 --first-seed 1 --png "$tmp/fig9.png" \
  >"$tmp/out" 2>"$tmp/err" || { echo "FAIL: lane-embedder maze exited $?"; cat "$tmp/err"; exit 1; }
/usr/bin/python3 - "$tmp/out" "$tmp/fig9.png" <<'PY'
import json, math, os, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
rows = [l for l in lines if l["name"] == "maze_table2"]
summary = [l for l in lines if l["name"] == "maze_table2_seeds"]
assert len(rows) == 2, f"want 2 seed rows, got {len(rows)}"
for r in rows:
    assert abs(r["pixel_ratio"] - 1.03) < 0.01, f"pixel ratio {r['pixel_ratio']}, want 1.03"
    if r["served"]:
        assert math.isfinite(r["latent_ratio"]) and r["latent_ratio"] > 0, r
assert len(summary) == 1 and summary[0]["of"] == 2, summary
png = open(sys.argv[2], "rb").read(8)
assert png == b"\x89PNG\r\n\x1a\n" and os.path.getsize(sys.argv[2]) > 1000, "no heat map PNG"
print("ok:", [(r["seed"], r.get("latent_ratio"), r["pixel_ratio"]) for r in rows])
PY
