#!/usr/bin/python3
"""Summary of one run, from its database, as JSON lines (CONVENTIONS.md):
first_success_step (run env steps at the first successful episode, training or evaluation; -1 if none),
steps_to_80pct (run env steps at the first evaluation where the last `window` evaluation episodes
reach >= 80% success; -1 if never), rounds_to_80pct (the same point counted in evaluation rounds, 1 = an
actor's first round: two runs reaching 80% in the same round tie, whatever steps the round came at;
-1 if never), final_success (success of the last `window` evaluation episodes),
train_success (fraction of the training episodes, exploring policy, that reached the goal: a
learning-speed measure over the whole budget with one-episode resolution; -1 if none),
env_steps (online env steps stored by the replay over the whole run, resumes included),
wall_s (running time: the sum over the run's segments, each from its start or resume to its last
sign of life, the monitor's alive mark or the end; the gaps between a stop and a resume are not
counted), best_policy_version and best_policy_success (the best-evaluated stored policy; -1 if
none), eval_steps (env steps of the evaluation episodes, which env_steps does not count).
eval_rounds() lists every evaluation round's successes (not printed here).
`window` is one evaluation round of the run, actor.count x actor.eval_episodes from the config.yaml
and overrides.txt beside lane.db (10 where they are missing).
Usage: run_summary.py lane.db [window]"""
import json
import os
import sqlite3
import sys

import yaml


def eval_window(db_path, default=10):
    """Evaluation episodes per round of the run whose lane.db this is: actor.count x actor.eval_episodes
    (the overrides.txt beside it over its config.yaml); `default` where either is not given."""
    run = os.path.dirname(os.path.abspath(db_path))
    keys = {}
    try:
        with open(os.path.join(run, "config.yaml")) as f:
            actor = (yaml.safe_load(f) or {}).get("actor") or {}
        keys = {f"actor.{k}": v for k, v in actor.items()}
        with open(os.path.join(run, "overrides.txt")) as f:
            for line in f:
                k, sep, v = line.strip().partition("=")
                if sep:
                    keys[k] = v
        return int(keys["actor.count"]) * int(keys["actor.eval_episodes"])
    except (OSError, KeyError, ValueError, AttributeError, yaml.YAMLError):
        return default


def has_table(db, name):
    return db.execute("SELECT 1 FROM sqlite_master WHERE type='table' AND name=?", (name,)).fetchone() is not None


def episodes(db):
    """The run's episodes in time order as (run step, success, eval, utime, actor, actor steps), and
    its evaluation episodes as (run step, success, round). An episode's run step is at least the
    actors' own steps so far (the monitor's stored count lagged at a run's start before 2026-12-17:
    a success 37 steps in was recorded at step 0). An actor's evaluation round: its eval episodes
    at one actor_env_steps value (it does not step the env for training while it evaluates);
    rounds numbered 1, 2, ... per actor."""
    eps = db.execute("SELECT run_env_steps, success, eval, utime, actor_id, actor_env_steps FROM episodes "
                     "ORDER BY utime").fetchall() if has_table(db, "episodes") else []
    latest, bounded = {}, []
    for s, ok, ev, t, actor, actor_steps in eps:
        latest[actor] = max(latest.get(actor, 0), actor_steps)
        bounded.append((max(s, sum(latest.values())), ok, ev, t, actor, actor_steps))
    round_steps = {}
    for _, _, ev, _, actor, actor_steps in bounded:
        if ev:
            round_steps.setdefault(actor, set()).add(actor_steps)
    round_of = {a: {v: i + 1 for i, v in enumerate(sorted(vs))} for a, vs in round_steps.items()}
    evals = [(s, ok, round_of[a][st]) for s, ok, ev, _, a, st in bounded if ev]
    return bounded, evals


def eval_rounds(db_path):
    """Every evaluation round of the run as [round, run step, successes, episodes]: round k pools
    every actor's k-th round, at the run step of its last episode."""
    _, evals = episodes(sqlite3.connect(db_path))
    rounds = {}
    for s, ok, k in evals:
        r = rounds.setdefault(k, [k, 0, 0, 0])
        r[1], r[2], r[3] = max(r[1], s), r[2] + ok, r[3] + 1
    return [rounds[k] for k in sorted(rounds)]


def summary(db_path, window=None):
    window = window or eval_window(db_path)
    db = sqlite3.connect(db_path)
    has = lambda t: has_table(db, t)
    eps, evals = episodes(db)
    eval_steps = db.execute("SELECT COALESCE(SUM(length), 0) FROM episodes WHERE eval=1").fetchone()[0] \
        if has("episodes") else 0
    first = next((s for s, ok, ev, *_ in eps if ok), -1)
    to80, rounds80 = -1, -1
    for i in range(window - 1, len(evals)):
        w = evals[i - window + 1:i + 1]
        if sum(ok for _, ok, _ in w) >= 0.8 * window:
            to80, rounds80 = evals[i][0], evals[i][2]
            break
    last = evals[-window:]
    final = sum(ok for _, ok, _ in last) / len(last) if last else -1.0
    train = [ok for _, ok, ev, *_ in eps if not ev]
    train_success = sum(train) / len(train) if train else -1.0
    steps = max([s for s, *_ in eps], default=0)
    stored = db.execute("SELECT value FROM replay_meta WHERE key='online_ingested'").fetchone() \
        if has("replay_meta") else None
    if stored:  # the replay's count: evicted transitions included
        steps = max(steps, stored[0])
    elif has("records"):
        online = db.execute("SELECT COUNT(*) FROM records WHERE is_demo=0 AND step>0").fetchone()[0]
        steps = max(steps, online)
    wall = wall_seconds(db) if has("run_events") else 0.0
    best = db.execute("SELECT policy_version, success FROM best_policy WHERE id=1").fetchone() \
        if has("best_policy") else None
    return {"first_success_step": first, "steps_to_80pct": to80, "rounds_to_80pct": rounds80, "final_success": final,
            "train_success": train_success, "env_steps": steps, "wall_s": wall,
            "best_policy_version": best[0] if best else -1, "best_policy_success": best[1] if best else -1.0,
            "eval_steps": eval_steps}


def wall_seconds(db):
    """Running time: each segment runs from a 'start' / 'resume' event to the last 'alive' or 'end'
    event before the next segment starts."""
    events = db.execute("SELECT utime, event FROM run_events ORDER BY utime").fetchall()
    starts = [t for t, e in events if e in ("start", "resume")]
    total = 0.0
    for i, t0 in enumerate(starts):
        t1 = starts[i + 1] if i + 1 < len(starts) else float("inf")
        ends = [t for t, e in events if e in ("alive", "end") and t0 <= t < t1]
        if ends:
            total += (max(ends) - t0) / 1e6
    return total


if __name__ == "__main__":
    s = summary(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else None)
    units = {"first_success_step": "steps", "steps_to_80pct": "steps", "rounds_to_80pct": "rounds",
             "final_success": "fraction",
             "train_success": "fraction",
             "env_steps": "steps", "wall_s": "s", "best_policy_version": "version",
             "best_policy_success": "fraction", "eval_steps": "steps"}
    for k, v in s.items():
        print(json.dumps({"bench": "run", "name": k, "value": v, "unit": units[k]}))
