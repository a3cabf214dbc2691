#!/usr/bin/python3
"""The exploration bonus's reach by demo phase during a run (issue 54): `lane-embedder near` on
every model the run's embedder kept (embedder.keep_every), each on the records stored up to that
model's env steps (--until-env-step: the experience it saw), plotted against env steps.
Three panels: the states within the run's gate (embedder.epsilon_scale x epsilon), over all
states and over the episodes that reached the goal; which quarter of the demos (t*/T) the states
within the gate match; and, for the goal episodes' states by the quarter of their own episode, the
fraction within the gate of a demo state of that same quarter.
Every measurement is one JSON line in --jsonl (appended; a rerun measures only the models not
there yet, so it resumes). The figure is drawn from --jsonl alone with --plot-only.
Usage: reach_by_phase.py --run runs/bench-stack-lane-s0 [--max-states 20000]
                         [--jsonl docs/results/reach_stack.jsonl] [--png docs/results/reach_<run>.png]
       reach_by_phase.py --run runs/R --plot-only   (the figure from the lines already measured)"""
import argparse
import json
import os
import sqlite3
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "build", "bin")
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import rundir  # noqa: E402

QUARTERS = ["first", "second", "third", "last"]


def die(msg):
    sys.exit(f"reach_by_phase.py: {msg}")


def gate(run):
    """embedder.epsilon_scale of the run's config and overrides."""
    out = subprocess.run([os.path.join(BIN, "lane-embedder"), *rundir.config_args(run), "--print-config"],
                         capture_output=True, text=True)
    if out.returncode != 0:
        die(f"lane-embedder --print-config on {run}: {(out.stderr.strip().splitlines() or ['failed'])[-1]}")
    for line in out.stdout.splitlines():
        k, sep, v = line.split("  #", 1)[0].partition(": ")
        if sep and k == "embedder.epsilon_scale":
            return float(v)
    die("embedder.epsilon_scale not in lane-embedder --print-config")


def kept_models(db):
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute("SELECT model_version, env_steps FROM embedder_checkpoints ORDER BY env_steps").fetchall()
    finally:
        con.close()


def measured(path, run, max_states):
    done = set()
    if os.path.exists(path):
        for line in open(path):
            if line.strip():
                d = json.loads(line)
                if d.get("run") == run and d.get("max_states") == max_states:
                    done.add(d["model_version"])
    return done


def measure(run, version, env_steps, max_states):
    db = os.path.join(run, "lane.db")
    cmd = [os.path.join(BIN, "lane-embedder"), "near", "--model", db, "--records", db, "--model-version",
           str(version), "--until-env-step", str(env_steps), "--max-states", str(max_states), "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        die(f"{' '.join(cmd)}: {(out.stderr.strip().splitlines() or ['failed'])[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def plot(rows, g, png, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows = sorted(rows, key=lambda d: d["model_env_steps"])
    gi = rows[0]["radii"].index(g)
    x = [d["model_env_steps"] for d in rows]
    fig, ax = plt.subplots(1, 3, figsize=(15, 4))
    ax[0].plot(x, [100 * d["within"][gi] for d in rows], label="all states")
    ax[0].plot(x, [100 * d["within_goal_episodes"][gi] for d in rows], label="states of goal episodes")
    ax[0].set_title(f"states within the gate ({g:g} epsilon)")
    ax[0].set_ylabel("%")
    for q, name in enumerate(QUARTERS):
        ax[1].plot(x, [100 * d["phase"][gi][q] for d in rows], label=f"{name} quarter")
        ax[2].plot(x, [100 * d["in_phase"][gi][q] for d in rows], label=f"{name} quarter")
    ax[1].set_title("demo quarter matched, of the states within the gate")
    ax[2].set_title("goal episodes' states near their own demo quarter")
    for a in ax:
        a.set_xlabel("env steps (the model's)")
        a.set_ylim(0, 100)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--run", required=True, help="the run directory (runs/<name>)")
    p.add_argument("--max-states", type=int, default=20000, help="non-demo states per measurement at most")
    p.add_argument("--jsonl", help="measurements, appended (default docs/results/reach_<task>.jsonl)")
    p.add_argument("--png", help="the figure (default docs/results/reach_<run>.png)")
    p.add_argument("--plot-only", action="store_true", help="draw the figure from --jsonl, measure nothing")
    a = p.parse_args()
    run = a.run.rstrip("/")
    name = os.path.basename(run)
    db = os.path.join(run, "lane.db")
    if not os.path.exists(db):
        die(f"no {db}")
    task = rundir.train_args(run).get("task") or die(f"{run}/train.args has no task")
    jsonl = a.jsonl or os.path.join(ROOT, "docs", "results", f"reach_{task}.jsonl")
    png = a.png or os.path.join(ROOT, "docs", "results", f"reach_{name}.png")
    g = gate(run)
    if not a.plot_only:
        models = kept_models(db)
        if not models:
            die(f"{db} holds no embedder model")
        done = measured(jsonl, name, a.max_states)
        todo = [(v, e) for v, e in models if v not in done]
        for i, (v, e) in enumerate(todo):
            d = measure(run, v, e, a.max_states)
            d.update(run=name, task=task, gate=g, max_states=a.max_states)
            with open(jsonl, "a") as f:
                f.write(json.dumps(d, sort_keys=True) + "\n")
            gi = d["radii"].index(g) if g in d["radii"] else None
            reach = f"{100 * d['within'][gi]:.1f}% within the gate" if gi is not None else "(gate not a radius)"
            print(f"[{i + 1}/{len(todo)}] model v{v} at {e} env steps: {d['states']} states, {reach}", flush=True)
    rows = [json.loads(l) for l in open(jsonl) if l.strip()] if os.path.exists(jsonl) else []
    rows = [d for d in rows if d.get("run") == name and d.get("max_states") == a.max_states]
    if not rows:
        die(f"no measurement of {name} in {jsonl}")
    if g not in rows[0]["radii"]:
        die(f"the gate {g:g} epsilon is not one of near's radii {rows[0]['radii']}")
    plot(rows, g, png, f"{name}: the bonus's reach by demo phase ({len(rows)} kept models)")
    print(f"wrote {png} from {len(rows)} measurements in {jsonl}")


if __name__ == "__main__":
    main()
