#!/usr/bin/python3
"""Writes one block of docs/RESULTS.md from the run databases of `lane bench-learning`: a table
(first success step, step at which eval success >= 80%, final success, the success of the last
five evaluation rounds pooled, training-episode success, wall time; per seed and mean per
variant) and the mean learning curves per variant as a PNG.
Every run's summary and evaluation curve is also kept in docs/results/<task>_runs.jsonl (one JSON
object per run, replaced when the run is given again), and the section is written from that
record: variants and seeds of earlier benches stay in the table when their run directories are
gone (runs/ is not in git) or were not rerun. Rows carried over from tables written before the
record existed have no curve and no rounds_to_80pct (null).
The block lies between the markers <!-- results.py NAME N demos S steps begin --> and <!-- ...
end -->; only that text is replaced, so prose around it stays. A section with the block's heading
but without the markers (written by hand) is never overwritten: the block then goes to
docs/results/NAME_section.md. The PNG is not overwritten when a variant of the table has no curve
(a row carried over from before the record) that the existing plot may have drawn while its runs
still existed (its block does not say the curve is missing); the new plot then goes to
results/NAME_curves_new.png.
Usage: results.py --task T --demos N --steps S --out docs [--variants A,B] [--name NAME]
                  [--command TEXT] [--record-only] [runs/bench-T-<variant>-s<seed> ...]
       results.py --task T --demos N --steps S --out docs --recorded RUN
       results.py --current | --check [--out docs] [--bin build/bin]
--current: write the first screen of docs/RESULTS.md, the rows measured with today's configs
  (scripts/current_results.py); --check: exit 1 when that table is stale or the summary cites a
  configuration that is not current.
--record-only: only add the given runs to the record (no block, no PNG): `lane bench-learning`
  records each run as it finishes, so a new checkout (runs/ is not in git) does not rerun it.
--recorded RUN: exit 0 when the record holds RUN (e.g. bench-lift-modem-s0) at these demos and
  steps with its final evaluation, 1 when not.
--variants: only these variants in the block (default: every variant recorded at these demos/steps).
--name: the block's and the PNG's name (default: the task).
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
from run_summary import eval_rounds, eval_window, summary  # noqa: E402
import current_results  # noqa: E402

import matplotlib  # noqa: E402
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def eval_curve(db_path):
    window = eval_window(db_path)  # the success of the last evaluation round at every eval episode
    db = sqlite3.connect(db_path)
    rows = db.execute("SELECT run_env_steps, success FROM episodes WHERE eval=1 ORDER BY utime").fetchall()
    xs, ys, acc = [], [], []
    for s, ok in rows:
        acc = (acc + [ok])[-window:]
        xs.append(s)
        ys.append(sum(acc) / len(acc))
    return xs, ys


def provenance(run):
    """Which configuration and build a run is (its provenance.jsonl, one line per segment): the config
    fingerprint (None when a segment has none, "mixed" when segments differ: never current), the
    commits in order (+dirty: the tree had changes), the first segment's date and CPU."""
    segs = []
    try:
        segs = [json.loads(line) for line in open(os.path.join(run, "provenance.jsonl")) if line.strip()]
    except (OSError, ValueError):
        pass
    fps = {p.get("config_fingerprint") for p in segs}
    commits = []
    for p in segs:
        c = (p.get("git_commit") or "unknown")[:12] + ("+dirty" if p.get("git_dirty") else "")
        if c not in commits:
            commits.append(c)
    return {"fingerprint": None if not segs or None in fps else fps.pop() if len(fps) == 1 else "mixed",
            "commits": commits,
            "date": datetime.date.fromtimestamp(segs[0]["utime"] / 1e6).isoformat() if segs else None,
            "cpu": segs[0].get("cpu_model") if segs else None}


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


LAST_ROUNDS = 5


def last_rounds_success(rounds, k=LAST_ROUNDS):
    """The success of a run's last k evaluation rounds pooled (their successes over their episodes;
    the final round included), or None when the record has no rounds (runs recorded before them)."""
    last = (rounds or [])[-k:]
    episodes = sum(n for _, _, _, n in last)
    return sum(ok for _, _, ok, _ in last) / episodes if episodes else None


def missing_note(variants):
    return "No curve recorded for " + ", ".join(variants) + " (rows from before the record): not in the plot."


def round_lines(by_variant, rounds):
    """Each run's evaluation rounds: success in % of the round's episodes, ten rounds a line, each
    line led by its first round's number and the run step (thousands) that round ended at."""
    lines = ["", "Evaluation success per round, in % (round k: every actor's k-th evaluation; `k @ s`: round k "
             "ended at s thousand env steps):", "", "```"]
    for v, rs in by_variant.items():
        for seed, _, _ in sorted(rs):
            label = f"{v} s{seed}"
            rr = rounds.get((v, seed))
            if not rr:
                lines.append(f"{label:<16}not recorded")
                continue
            for i in range(0, len(rr), 10):
                chunk = rr[i:i + 10]
                values = "".join(f"{100 * ok / n:5.0f}" for _, _, ok, n in chunk)
                lines.append(f"{label if i == 0 else '':<16}{chunk[0][0]:>3} @ {chunk[0][1] / 1000:5.1f}k:{values}")
    return lines + ["```"]


def comparison(by_variant):
    """lane against every other variant, each other lane_* variant (LaNE with a change) against
    the variants that are not LaNE (its ablations and baselines), and the lane_* variants against
    each other (in name order: a one-sided test for the first)."""
    refs = [r for r in by_variant if r == "lane"] + sorted(r for r in by_variant if r.startswith("lane_"))
    if not refs:
        return []
    lines = ["", "Each LaNE variant against the others, over seeds (one-sided exact Mann-Whitney test: U = seed "
             "pairs the first wins, ties 1/2; p = the chance of a result at least this favourable to the first "
             "if the variant made no difference):", ""]
    values = lambda v, k: [s[k] for _, _, s in by_variant[v]]
    for ref in refs:
        for v in by_variant:
            if v == ref or (ref != "lane" and v.startswith("lane") and (v == "lane" or v < ref)):
                continue
            parts = []
            for k, name, better in [("train_success", "train success", higher),
                                    ("rounds_to_80pct", "eval >= 80% in rounds", fewer_steps),
                                    ("last_rounds_success", f"last {LAST_ROUNDS} rounds", higher)]:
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
    ap.add_argument("--task")
    ap.add_argument("--demos", type=int)
    ap.add_argument("--steps", type=int)
    ap.add_argument("--out")
    ap.add_argument("--current", action="store_true", help="write the current table of RESULTS.md")
    ap.add_argument("--check", action="store_true", help="fail when RESULTS.md's current table is stale")
    ap.add_argument("--bin", help="the services' binaries (default: build/bin)")
    ap.add_argument("--variants", help="comma-separated variants of the block (default: all recorded)")
    ap.add_argument("--name", help="name of the block and its PNG (default: the task)")
    ap.add_argument("--command", help="how the runs were made (markdown)")
    ap.add_argument("--record-only", action="store_true", help="only record the given runs")
    ap.add_argument("--recorded", metavar="RUN", help="exit 0 when RUN is recorded at these demos/steps")
    ap.add_argument("runs", nargs="*")
    a = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if a.current or a.check:
        out = a.out or os.path.join(root, "docs")
        block, fps = current_results.table(root, a.bin or os.path.join(root, "build", "bin"), out, rank_test, higher,
                                           fewer_steps)
        path = os.path.join(out, "RESULTS.md")
        if a.check:
            sys.exit(0 if current_results.check(path, block, fps) else 1)
        current_results.write(path, block)
        print(block)
        return
    if a.task is None or a.demos is None or a.steps is None or a.out is None:
        ap.error("--task, --demos, --steps and --out are required (or --current / --check)")
    block_name = a.name or a.task
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", block_name):
        sys.exit(f"results.py: --name '{block_name}' must be letters, digits, '_', '.', '-'")
    wanted = set(a.variants.split(",")) if a.variants else None
    os.makedirs(os.path.join(a.out, "results"), exist_ok=True)
    record = os.path.join(a.out, "results", f"{a.task}_runs.jsonl")
    entries = {}
    if os.path.exists(record):
        for line in open(record):
            if line.strip():
                e = json.loads(line)
                entries[(e["run"], e["demos"], e["steps"])] = e  # a run name reused at another budget: its own row
    if a.recorded:
        e = entries.get((a.recorded, a.demos, a.steps))
        done = e and e["summary"]["final_success"] >= 0
        sys.exit(0 if done else 1)
    for r in a.runs:
        m = re.search(r"bench-[^-]+-(.+)-s(\d+)$", r.rstrip("/"))
        db = os.path.join(r, "lane.db")
        if not m or not os.path.exists(db):
            continue
        name = os.path.basename(r.rstrip("/"))
        entries[(name, a.demos, a.steps)] = {"run": name, "variant": m.group(1), "seed": int(m.group(2)), "demos": a.demos,
                         "steps": a.steps, "summary": summary(db), "curve": eval_curve(db), "rounds": eval_rounds(db),
                         **provenance(r)}
    with open(record, "w") as f:
        for e in sorted(entries.values(), key=lambda e: (e["variant"], e["seed"], e["steps"], e["demos"])):
            f.write(json.dumps(e, sort_keys=True) + "\n")
    if a.record_only:
        return
    by_variant, rounds = {}, {}
    for e in entries.values():
        if e["demos"] == a.demos and e["steps"] == a.steps and (wanted is None or e["variant"] in wanted):
            s = dict(e["summary"], last_rounds_success=last_rounds_success(e.get("rounds")))
            by_variant.setdefault(e["variant"], []).append((e["seed"], e["curve"], s))
            rounds[(e["variant"], e["seed"])] = e.get("rounds")
    # LaNE first, then LaNE with changes, then ablations and baselines.
    order = lambda v: (0 if v == "lane" else 1 if v.startswith("lane_") else 2, v)
    by_variant = {v: by_variant[v] for v in sorted(by_variant, key=order)}
    png = f"results/{block_name}_curves.png"
    missing_curves = [v for v, rs in by_variant.items() if all(c is None for _, c, _ in rs)]
    key = f"{block_name} {a.demos} demos {a.steps} steps"
    begin, end = f"<!-- results.py {key} begin -->", f"<!-- results.py {key} end -->"
    path = os.path.join(a.out, "RESULTS.md")
    text = open(path).read() if os.path.exists(path) else "# Results\n\n"
    i, j = text.find(begin), text.find(end)
    # The PNG drawn last time lacked the same variants' curves (its block says so): nothing of it is lost.
    drawn_without = i >= 0 and j > i and missing_note(missing_curves) in text[i:j]
    if missing_curves and os.path.exists(os.path.join(a.out, png)) and not drawn_without:
        png = f"results/{block_name}_curves_new.png"
    fig, ax = plt.subplots(figsize=(7, 4))
    heading = f"## {a.task}" if block_name == a.task else f"### {a.task} ({block_name})"
    variants_arg = f" --variants {a.variants}" if a.variants else ""
    lines = [f"{heading}: {a.demos} demo(s), {a.steps} env steps",
             "",
             "Produced by " + (a.command or f"`scripts/netns scripts/lane bench-learning --task {a.task} "
                               f"--demos {a.demos} --steps {a.steps}{variants_arg}`") +
             f" on {datetime.date.today().isoformat()} (this 2-core machine, all processes included). Steps "
             "are env steps of the whole run (2 actors); -1 = never. Train success: the fraction of training "
             f"episodes (exploring policy) that reached the goal over the whole run. Last {LAST_ROUNDS} rounds: the "
             f"evaluation success of the run's last {LAST_ROUNDS} rounds pooled (- = not recorded).",
             "",
             f"| variant | seed | first success | eval >= 80% at | final success | last {LAST_ROUNDS} rounds | train success | "
             "wall s |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    fmt = lambda x: "-" if x is None else f"{x:.2f}"
    for v, rs in by_variant.items():
        rs.sort()
        for seed, _, s in rs:
            lines.append(f"| {v} | {seed} | {s['first_success_step']} | {s['steps_to_80pct']} | "
                         f"{s['final_success']:.2f} | {fmt(s['last_rounds_success'])} | {s['train_success']:.2f} | "
                         f"{s['wall_s']:.0f} |")
        n = len(rs)
        reached = [s["steps_to_80pct"] for _, _, s in rs if s["steps_to_80pct"] >= 0]
        mean = lambda k: sum(s[k] for _, _, s in rs) / n
        last = [s["last_rounds_success"] for _, _, s in rs]
        lines.append(f"| **{v} mean** | {n} seeds | {mean('first_success_step'):.0f} | "
                     f"{(sum(reached) / len(reached)) if reached else -1:.0f} ({len(reached)}/{n} reached) | "
                     f"**{mean('final_success'):.2f}** | {fmt(None if None in last else sum(last) / n)} | "
                     f"{mean('train_success'):.2f} | {mean('wall_s'):.0f} |")
        # Mean curve on a common grid of env steps, ending at the final evaluation (taken a few
        # steps past the budget, when the actors stop).
        curves = [c for _, c, _ in rs if c is not None]
        if not curves:
            continue
        grid = list(range(0, a.steps + 1, max(1, a.steps // 40)))
        last_x = max((xs[-1] for xs, _ in curves if xs), default=0)
        if last_x > grid[-1]:
            grid.append(last_x)
        per_seed = []  # at each grid step, every seed's value
        for g in grid:
            vals = []
            for xs, ys in curves:
                last = 0.0
                for x, y in zip(xs, ys):
                    if x <= g:
                        last = y
                vals.append(last)
            per_seed.append(vals)
        mean_curve = [sum(vals) / len(vals) for vals in per_seed]
        line, = ax.plot(grid, mean_curve, label=f"{v} ({len(curves)} seeds)")
        if len(curves) > 1:  # the spread across seeds: lowest to highest
            ax.fill_between(grid, [min(vals) for vals in per_seed], [max(vals) for vals in per_seed],
                            color=line.get_color(), alpha=0.15, linewidth=0)
    ax.set(xlabel="env steps", ylabel="eval success (mean; band: seeds' range)", ylim=(-0.05, 1.05),
           title=f"{a.task}, {a.demos} demo(s)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, png), dpi=100)
    lines += round_lines(by_variant, rounds)
    lines += comparison(by_variant)
    if missing_curves:
        lines += ["", missing_note(missing_curves)]
    lines += ["", f"![{block_name} curves]({png})", ""]
    block = begin + "\n" + "\n".join(lines) + "\n" + end + "\n"
    if i >= 0 and j > i:
        text = text[:i] + block + text[j + len(end) + 1:]
    elif re.search(rf"^{re.escape(lines[0])}$", text, re.M):
        aside = os.path.join(a.out, "results", f"{block_name}_section.md")
        open(aside, "w").write(block)
        print(f"results.py: {path} has a hand-written section '{lines[0]}'; not overwritten. "
              f"The generated block is in {aside} (add it with its markers to have it replaced next time).")
        text = None
    else:  # a new block: after its task's section when there is one, else at the end
        m = re.search(rf"^## {re.escape(a.task)}:", text, re.M)
        k = text.find("\n## ", m.end()) + 1 if m else 0
        if k > 0:
            text = text[:k] + block + "\n" + text[k:]
        else:
            text = text.rstrip("\n") + "\n\n" + block
    if text is not None:
        open(path, "w").write(text)
    print(block)


if __name__ == "__main__":
    main()
