#!/usr/bin/python3
"""What a run's learning looked like from inside, against env steps, for runs side by side (a
campaign's seeds and variants): the embedder's gate epsilon and the fraction of its states within
it (one point per model it served; `lane-monitor` records them in the `metrics` table), and the
learner's mean LaNE bonus of its batches and mean Q1 (the `learner_metrics` table). The learner's
own env_steps metric maps every row's time to the run's env steps (interpolated between its
reports); a run without a metric has no line in that panel.
Usage: run_diagnostics.py --png OUT.png [--jsonl OUT.jsonl] RUN_DIR [RUN_DIR ...]
--jsonl: also one JSON line per run and metric: its first, middle and last values and the env
steps they were at (CONVENTIONS.md's shape: bench, name, value, unit)."""
import argparse
import bisect
import json
import os
import sqlite3
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_summary import has_table  # noqa: E402

PANELS = [("embedder", "embedder_epsilon", "gate epsilon (embedder)"),
          ("embedder", "embedder_near_fraction", "states within the gate (embedder)"),
          ("learner", "mean_bonus", "mean bonus of the learner's batches"),
          ("learner", "q1_mean", "mean Q1 of the learner's batches")]


def step_map(db):
    """(utimes, env steps) of the learner's env_steps reports, in time order, never decreasing."""
    if not has_table(db, "learner_metrics"):
        return [], []
    rows = db.execute("SELECT utime, value FROM learner_metrics WHERE name='env_steps' ORDER BY utime").fetchall()
    ts, es, top = [], [], 0.0
    for t, v in rows:
        top = max(top, v)
        ts.append(t)
        es.append(top)
    return ts, es


def at_steps(ts, es, t):
    """The env steps at time t: linear between the two reports around it, clamped at the ends."""
    i = bisect.bisect_left(ts, t)
    if i == 0:
        return es[0]
    if i == len(ts):
        return es[-1]
    t0, t1 = ts[i - 1], ts[i]
    return es[i - 1] + (es[i] - es[i - 1]) * (t - t0) / (t1 - t0) if t1 > t0 else es[i]


def series(db, ts, es, source, name):
    if not ts:
        return [], []
    if source == "learner":
        rows = db.execute("SELECT utime, value FROM learner_metrics WHERE name=? AND value IS NOT NULL ORDER BY utime",
                          (name,)).fetchall() if has_table(db, "learner_metrics") else []
    else:
        rows = db.execute("SELECT utime, value FROM metrics WHERE source=? AND name=? ORDER BY utime",
                          (source, name)).fetchall() if has_table(db, "metrics") else []
    return [at_steps(ts, es, t) for t, _ in rows], [v for _, v in rows]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--png", required=True, help="the figure")
    ap.add_argument("--jsonl", help="also these JSON lines")
    ap.add_argument("runs", nargs="+", help="run directories (each with its lane.db)")
    a = ap.parse_args()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    out = []
    for run in a.runs:
        path = os.path.join(run, "lane.db")
        if not os.path.exists(path):
            sys.exit(f"run_diagnostics.py: {path} does not exist")
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
        ts, es = step_map(db)
        label = os.path.basename(run.rstrip("/"))
        for ax, (source, name, title) in zip(axes.flat, PANELS):
            xs, ys = series(db, ts, es, source, name)
            if not xs:
                continue
            ax.plot(xs, ys, label=label, linewidth=1)
            for k in (0, len(xs) // 2, len(xs) - 1):
                out.append({"bench": "run_diagnostics", "run": label, "name": name, "value": ys[k], "unit": "value",
                            "env_steps": round(xs[k])})
    for ax, (_, _, title) in zip(axes.flat, PANELS):
        ax.set(xlabel="env steps", title=title)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(a.png, dpi=100)
    if a.jsonl:
        with open(a.jsonl, "w") as f:
            for o in out:
                f.write(json.dumps(o, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
