#!/usr/bin/python3
"""scripts/run_diagnostics.py on a run database made by hand: the env steps every metric row is
put at, worked out below, the figure and the JSON lines."""
import json
import os
import sqlite3
import subprocess
import sys
import tempfile

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(root, "scripts"))
from run_diagnostics import at_steps, series, step_map  # noqa: E402

with tempfile.TemporaryDirectory() as tmp:
    run = os.path.join(tmp, "bench-toy-lane-s0")
    os.makedirs(run)
    db = sqlite3.connect(os.path.join(run, "lane.db"))
    db.execute("CREATE TABLE learner_metrics (utime INTEGER, updates INTEGER, name TEXT, value REAL)")
    db.execute("CREATE TABLE metrics(utime INTEGER, source TEXT, name TEXT, value REAL)")
    # The learner's env_steps: 0 at t=100, 1,000 at t=200, then a report that went back (900, a
    # replay restarted and forgot its evictions) at t=300: kept at 1,000; 3,000 at t=400.
    db.executemany("INSERT INTO learner_metrics VALUES(?,?,?,?)",
                   [(100, 0, "env_steps", 0), (200, 10, "env_steps", 1000), (300, 20, "env_steps", 900),
                    (400, 30, "env_steps", 3000), (200, 10, "q1_mean", 5.0), (400, 30, "q1_mean", 7.5)])
    # Embedder models at t=150 (halfway between 0 and 1,000: 500 steps), t=50 (before the first
    # report: 0) and t=350 (halfway between 1,000 and 3,000: 2,000).
    db.executemany("INSERT INTO metrics VALUES(?,?,?,?)",
                   [(150, "embedder", "embedder_epsilon", 0.5), (50, "embedder", "embedder_epsilon", 0.4),
                    (350, "embedder", "embedder_epsilon", 0.7), (350, "monitor", "embedder_epsilon", 9.0)])
    db.commit()
    ts, es = step_map(db)
    assert (ts, es) == ([100, 200, 300, 400], [0, 1000, 1000, 3000]), (ts, es)
    assert at_steps(ts, es, 450) == 3000
    assert series(db, ts, es, "embedder", "embedder_epsilon") == ([0, 500, 2000], [0.4, 0.5, 0.7])
    assert series(db, ts, es, "learner", "q1_mean") == ([1000, 3000], [5.0, 7.5])
    assert series(db, ts, es, "learner", "mean_bonus") == ([], [])
    png, jsonl = os.path.join(tmp, "d.png"), os.path.join(tmp, "d.jsonl")
    subprocess.run([sys.executable, os.path.join(root, "scripts", "run_diagnostics.py"), "--png", png, "--jsonl", jsonl,
                    run], check=True)
    assert os.path.getsize(png) > 0
    lines = [json.loads(l) for l in open(jsonl)]
    eps = [(o["env_steps"], o["value"]) for o in lines if o["name"] == "embedder_epsilon"]
    assert eps == [(0, 0.4), (500, 0.5), (2000, 0.7)], eps  # first, middle, last
    assert all(o["run"] == "bench-toy-lane-s0" for o in lines)
    missing = subprocess.run([sys.executable, os.path.join(root, "scripts", "run_diagnostics.py"), "--png", png,
                              os.path.join(tmp, "nowhere")], capture_output=True, text=True)
    assert missing.returncode != 0 and "does not exist" in missing.stderr, missing.stderr
print("run diagnostics: ok")
