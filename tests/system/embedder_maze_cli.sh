#!/usr/bin/env bash
# `lane-embedder maze` (the paper's Table 2 and Fig. 9, docs/EMBEDDER.md) runs end to end on a
# small setting (1,000 interactions, 1,200 steps, one model seed, ~35 s): its JSON line with a
# served model and a finite latent ratio, the pixel ratio of the fixed states a, b, c (no model:
# 1.03, EMBEDDER.md), the summary line, and the heat map PNG. At fewer steps the latent is still
# refused as collapsed. That the latent ratio beats the pixels' is checked at 2,500 steps by
# lane_point_maze_test (1.53 against 1.03); here, at 1,200, it was 1.12 on this machine.
set -uo pipefail
bin=${LANE_BIN:?}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
"$bin/lane-embedder" maze --interactions 1000 --steps 1200 --seeds 1 --first-seed 1 --png "$tmp/fig9.png" \
  >"$tmp/out" 2>"$tmp/err" || { echo "FAIL: lane-embedder maze exited $?"; cat "$tmp/err"; exit 1; }
/usr/bin/python3 - "$tmp/out" "$tmp/fig9.png" <<'PY'
import json, math, os, sys
lines = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
rows = [l for l in lines if l["name"] == "maze_table2"]
summary = [l for l in lines if l["name"] == "maze_table2_seeds"]
assert len(rows) == 1, f"want 1 seed row, got {len(rows)}"
r = rows[0]
assert abs(r["pixel_ratio"] - 1.03) < 0.01, f"pixel ratio {r['pixel_ratio']}, want 1.03"
assert r["served"], f"model refused: {r}"
assert math.isfinite(r["latent_ratio"]) and r["latent_ratio"] > 0, r
assert len(summary) == 1 and summary[0]["of"] == 1 and summary[0]["served"] == 1, summary
png = open(sys.argv[2], "rb").read(8)
assert png == b"\x89PNG\r\n\x1a\n" and os.path.getsize(sys.argv[2]) > 1000, "no heat map PNG"
print("ok:", [(r["seed"], r.get("latent_ratio"), r["pixel_ratio"]) for r in rows])
PY
