#!/usr/bin/python3
"""Writes one task's section of docs/RESULTS.md from the run databases of `lane bench-learning`:
a table (first success step, step at which eval success >= 80%, final success, training-episode
success, wall time; per seed and mean per variant) and the mean learning curves per variant as a PNG.
Every run's summary and evaluation curve is also kept in docs/results/<task>_runs.jsonl (one JSON
object per run, replaced when the run is given again), and the section is written from that
record: variants and seeds of earlier benches stay in the table when their run directories are
gone (runs/ is not in git) or were not rerun. Rows carried over from tables written before the
record existed have no curve and no rounds_to_80pct (null).
Usage: results.py --task T --demos N --steps S --out docs [--command TEXT] [runs/bench-T-<variant>-s<seed> ...]
--command: how the runs were made (default: the `lane bench-learning` command of these arguments)."""
import argparse
import datetime
import itertools
import json
import os
import re
import sqlite3
import sys

sys.path.insert(0, os.path.dirname(__file__))
from run_summary import summary  # noqa: E402

import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def eval_curve(db_path, window=10):
    db = sqlite3.connect(db_path)
    rows = db.execute("SELECT run_env_steps, success FROM episodes WHERE eval=1 ORDER BY utime").fetchall()
    xs, ys, acc = [], [], []
    for s, ok in rows:
        acc = (acc + [ok])[-window:]
        xs.append(s)
        ys.append(sum(acc) / len(acc))
    return xs, ys


def rank_test(a, b, better):
    """One-sided exact Mann-Whitney test that values `a` beat values `b`: returns (U, pairs, p) with
    U = seed pairs a wins (ties count 1/2) and p = the fraction of all splits of the pooled values
    into groups of len(a) and len(b) whose U is at least the observed one (no difference: every
    split equally likely). better(x, y) -> 1 if x beats y, 0.5 on a tie, 0 otherwise."""
    u = lambda xs, ys: sum(better(x, y) for x in xs for y in ys)
    pooled, observed = a + b, u(a, b)
    splits = list(itertools.combinations(range(len(pooled)), len(a)))
    hits = 0
    for idx in splits:
        xs = [pooled[i] for i in idx]
        ys = [pooled[i] for i in range(len(pooled)) if i not in idx]
        hits += u(xs, ys) >= observed - 1e-12
    return observed, len(a) * len(b), hits / len(splits)


def higher(x, y):
    return 1.0 if x > y else 0.5 if x == y else 0.0


def fewer_steps(x, y):  # steps to 80%: -1 (never) is the worst
    never_last = lambda v: float("inf") if v < 0 else v
    return higher(never_last(y), never_last(x))


def comparison(by_variant):
    """lane against every other variant, and each other lane_* variant (LaNE with a change) against
    the variants that are not LaNE (its ablations and baselines)."""
    refs = [r for r in by_variant if r == "lane"] + sorted(r for r in by_variant if r.startswith("lane_"))
    if not refs:
        return []
    lines = ["", "Each LaNE variant against the others, over seeds (one-sided exact Mann-Whitney test: U = seed "
             "pairs the first wins, ties 1/2; p = the chance of a result at least this favourable to the first "
             "if the variant made no difference):", ""]
    values = lambda v, k: [s[k] for _, _, s in by_variant[v]]
    for ref in refs:
        for v in by_variant:
            if v == ref or (ref != "lane" and v.startswith("lane")):
                continue
            parts = []
            for k, name, better in [("train_success", "train success", higher),
                                    ("rounds_to_80pct", "eval >= 80% in rounds", fewer_steps)]:
                a, b = values(ref, k), values(v, k)
                if None in a or None in b:
                    parts.append(f"{name}: not recorded for every run")
                    continue
                u, n, p = rank_test(a, b, better)
                parts.append(f"{name}: U = {u:g} of {n}, p = {p:.3f}")
            lines.append(f"- {ref} vs {v}: " + "; ".join(parts))
    return lines


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", required=True)
    ap.add_argument("--demos", type=int, required=True)
    ap.add_argument("--steps", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--command", help="how the runs were made (markdown)")
    ap.add_argument("runs", nargs="*")
    a = ap.parse_args()
    os.makedirs(os.path.join(a.out, "results"), exist_ok=True)
    record = os.path.join(a.out, "results", f"{a.task}_runs.jsonl")
    entries = {}
    if os.path.exists(record):
        for line in open(record):
            if line.strip():
                e = json.loads(line)
                entries[e["run"]] = e
    for r in a.runs:
        m = re.search(r"bench-[^-]+-(.+)-s(\d+)$", r.rstrip("/"))
        db = os.path.join(r, "lane.db")
        if not m or not os.path.exists(db):
            continue
        name = os.path.basename(r.rstrip("/"))
        entries[name] = {"run": name, "variant": m.group(1), "seed": int(m.group(2)), "demos": a.demos,
                         "steps": a.steps, "summary": summary(db), "curve": eval_curve(db)}
    with open(record, "w") as f:
        for e in sorted(entries.values(), key=lambda e: (e["variant"], e["seed"], e["steps"], e["demos"])):
            f.write(json.dumps(e, sort_keys=True) + "\n")
    by_variant = {}
    for e in entries.values():
        if e["demos"] == a.demos and e["steps"] == a.steps:
            by_variant.setdefault(e["variant"], []).append((e["seed"], e["curve"], e["summary"]))
    # LaNE first, then LaNE with changes, then ablations and baselines.
    order = lambda v: (0 if v == "lane" else 1 if v.startswith("lane_") else 2, v)
    by_variant = {v: by_variant[v] for v in sorted(by_variant, key=order)}
    png = f"results/{a.task}_curves.png"
    fig, ax = plt.subplots(figsize=(7, 4))
    lines = [f"## {a.task}: {a.demos} demo(s), {a.steps} env steps",
             "",
             "Produced by " + (a.command or f"`scripts/netns scripts/lane bench-learning --task {a.task} "
                               f"--demos {a.demos} --steps {a.steps}`") +
             f" on {datetime.date.today().isoformat()} (this 2-core machine, all processes included). Steps "
             "are env steps of the whole run (2 actors); -1 = never. Train success: the fraction of training "
             "episodes (exploring policy) that reached the goal over the whole run.",
             "",
             "| variant | seed | first success | eval >= 80% at | final success | train success | wall s |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for v, rs in by_variant.items():
        rs.sort()
        for seed, _, s in rs:
            lines.append(f"| {v} | {seed} | {s['first_success_step']} | {s['steps_to_80pct']} | "
                         f"{s['final_success']:.2f} | {s['train_success']:.2f} | {s['wall_s']:.0f} |")
        n = len(rs)
        reached = [s["steps_to_80pct"] for _, _, s in rs if s["steps_to_80pct"] >= 0]
        mean = lambda k: sum(s[k] for _, _, s in rs) / n
        lines.append(f"| **{v} mean** | {n} seeds | {mean('first_success_step'):.0f} | "
                     f"{(sum(reached) / len(reached)) if reached else -1:.0f} ({len(reached)}/{n} reached) | "
                     f"**{mean('final_success'):.2f}** | {mean('train_success'):.2f} | {mean('wall_s'):.0f} |")
        # Mean curve on a common grid of env steps, ending at the final evaluation (taken a few
        # steps past the budget, when the actors stop).
        curves = [c for _, c, _ in rs if c is not None]
        if not curves:
            continue
        grid = list(range(0, a.steps + 1, max(1, a.steps // 40)))
        last_x = max((xs[-1] for xs, _ in curves if xs), default=0)
        if last_x > grid[-1]:
            grid.append(last_x)
        mean_curve = []
        for g in grid:
            vals = []
            for xs, ys in curves:
                last = 0.0
                for x, y in zip(xs, ys):
                    if x <= g:
                        last = y
                vals.append(last)
            mean_curve.append(sum(vals) / len(vals))
        ax.plot(grid, mean_curve, label=f"{v} ({len(curves)} seeds)")
    ax.set(xlabel="env steps", ylabel="eval success (mean over seeds)", ylim=(-0.05, 1.05),
           title=f"{a.task}, {a.demos} demo(s)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, png), dpi=100)
    lines += comparison(by_variant)
    lines += ["", f"![{a.task} curves]({png})", ""]
    section = "\n".join(lines) + "\n"
    path = os.path.join(a.out, "RESULTS.md")
    text = open(path).read() if os.path.exists(path) else "# Results\n\n"
    start = text.find(f"## {a.task}:")
    if start >= 0:
        end = text.find("\n## ", start + 1)
        text = text[:start] + section + (text[end + 1:] if end >= 0 else "")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    open(path, "w").write(text)
    print(section)


if __name__ == "__main__":
    main()
