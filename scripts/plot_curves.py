#!/usr/bin/python3
"""Learning curves of a run: evaluation success rate and training return vs env steps.
Usage: plot_curves.py lane.db curves.png [--label NAME]  (several DBs: plot_curves.py a.db b.db out.png)"""
import sqlite3
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def load(db_path):
    db = sqlite3.connect(db_path)
    rows = db.execute("SELECT run_env_steps, success, eval, episode_return FROM episodes ORDER BY utime").fetchall()
    ev = [(s, ok) for s, ok, e, _ in rows if e]
    tr = [(s, r) for s, _, e, r in rows if not e]
    return ev, tr


def smooth(xs, k):
    out, acc = [], []
    for x in xs:
        acc.append(x)
        acc = acc[-k:]
        out.append(sum(acc) / len(acc))
    return out


def main(args):
    *dbs, out = args
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    for db in dbs:
        ev, tr = load(db)
        label = db.split("/")[-2] if "/" in db else db
        if ev:
            a1.plot([s for s, _ in ev], smooth([float(ok) for _, ok in ev], 10), label=label)
        if tr:
            a2.plot([s for s, _ in tr], smooth([r for _, r in tr], 10), label=label)
    a1.set(xlabel="env steps", ylabel="eval success (last 10 episodes)", ylim=(-0.05, 1.05), title="success")
    a2.set(xlabel="env steps", ylabel="training return (mean of 10)", title="return")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        if len(dbs) > 1:
            a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=100)


if __name__ == "__main__":
    main(sys.argv[1:])
