#!/usr/bin/python3
"""`lane summary` (scripts/run_summary.py) and the results table (scripts/results.py) on a run
database made by hand, every expected number worked out below."""
import json
import os
import sqlite3
import subprocess
import sys
import tempfile

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(root, "scripts"))
from run_summary import eval_rounds, summary  # noqa: E402
from results import fewer_steps, higher, last_rounds_success, rank_test  # noqa: E402


def make_db(path, second_round_ok, second_round_at=1001):
    db = sqlite3.connect(path)
    db.execute("CREATE TABLE episodes(actor_id INTEGER, episode_id INTEGER, success INTEGER, eval INTEGER,"
               " run_env_steps INTEGER, utime INTEGER, actor_env_steps INTEGER, length INTEGER)")
    db.execute("CREATE TABLE records(is_demo INTEGER, step INTEGER)")
    db.execute("CREATE TABLE run_events(utime INTEGER, event TEXT, detail TEXT)")
    rows, t = [], 0
    # Training episodes: 2 of 4 reach the goal, the first at 200 steps.
    for steps, ok in [(100, 0), (200, 1), (300, 0), (400, 1)]:
        t += 1
        rows.append((0, t, ok, 0, steps, t, steps, 40))
    # Evaluation round 1 at 500 steps: 5/10. Round 2 at 1001..1010 by default (actor 1 at 1000 of its own
    # steps throughout the round): second_round_ok of 10.
    for i, ok in enumerate([1, 1, 1, 1, 1, 0, 0, 0, 0, 0]):
        t += 1
        rows.append((1, t, ok, 1, 500, t, 250, 30 if ok else 80))
    for i in range(10):
        t += 1
        rows.append((1, t, 1 if i < second_round_ok else 0, 1, second_round_at + i, t, 500, 80))
    db.executemany("INSERT INTO episodes VALUES(?,?,?,?,?,?,?,?)", rows)
    # 1,200 online steps (step 0 of an episode is its reset, not a step), 5 demo records.
    db.executemany("INSERT INTO records VALUES(?,?)", [(0, 1 + i % 40) for i in range(1200)] +
                   [(0, 0)] * 30 + [(1, 1)] * 5)
    db.executemany("INSERT INTO run_events VALUES(?,?,?)", [(1_000_000, "start", "r"), (61_000_000, "end", "r")])
    db.commit()


def check(got, want):
    for k, v in want.items():
        assert abs(got[k] - v) < 1e-9, f"{k}: got {got[k]}, want {v}"


# Rank test by hand. [3, 4] vs [1, 2]: all 4 pairs won; of the 6 ways to pick 2 of the 4 values
# only {3, 4} wins all 4 -> p = 1/6. [1, 2] vs [1, 2]: U = 0.5 + 0 + 1 + 0.5 = 2; splits {1, 1}: 0,
# {2, 2}: 4, the four {1, 2}: 2 -> 5 of 6 reach 2.
assert rank_test([3, 4], [1, 2], higher) == (4, 4, 1 / 6)
assert rank_test([1, 2], [1, 2], higher) == (2, 4, 5 / 6)
# Steps: fewer is better, -1 (never) loses to any step count.
assert rank_test([500, 900], [-1, 1000], fewer_steps) == (4, 4, 1 / 6)
assert rank_test([-1], [700], fewer_steps) == (0, 1, 1.0)

with tempfile.TemporaryDirectory() as tmp:
    make_db(os.path.join(tmp, "a.db"), 10)
    # Window of the last 10 evaluations after k of round 2 (all succeeding): round 1's last 10-k
    # plus k -> 5, 5, 5, 5, 5, 5, 6, 7, 8: >= 8 first at k = 8, step 1008. Evaluation steps: round 1
    # 5 x 30 + 5 x 80 = 550, round 2 10 x 80 = 800 -> 1,350 (the training episodes' 160 not counted).
    check(summary(os.path.join(tmp, "a.db")), {"first_success_step": 200, "steps_to_80pct": 1008, "rounds_to_80pct": 2,
          "final_success": 1.0, "train_success": 0.5, "env_steps": 1200, "wall_s": 60.0, "eval_steps": 1350})
    # Its rounds: round 1's 10 episodes at run step max(500, 400 + 250) = 650 (actor 0 trained to
    # 400, actor 1 at 250 of its own), 5 succeeding; round 2 ends at 1010 with 10 of 10.
    assert eval_rounds(os.path.join(tmp, "a.db")) == [[1, 650, 5, 10], [2, 1010, 10, 10]]
    # The last 5 rounds pooled: both rounds here, 15 of 20; of six rounds with k of 10 in round k,
    # rounds 2-6: 20 of 50; a record without rounds has none.
    assert last_rounds_success(eval_rounds(os.path.join(tmp, "a.db"))) == 0.75
    assert last_rounds_success([[k, 100 * k, k, 10] for k in range(1, 7)]) == 0.4
    assert last_rounds_success(None) is None and last_rounds_success([]) is None
    # The same round 2 at other run steps (the other actor trained on meanwhile): same round count.
    make_db(os.path.join(tmp, "c.db"), 10, 1201)
    check(summary(os.path.join(tmp, "c.db")), {"steps_to_80pct": 1208, "rounds_to_80pct": 2})
    # An episode recorded at run step 0 by a monitor whose stored count lagged, its actor 100
    # steps in (and a success): the run was at least 100 steps in.
    lag = os.path.join(tmp, "lag.db")
    make_db(lag, 10)
    d = sqlite3.connect(lag)
    d.execute("UPDATE episodes SET run_env_steps=0, success=1 WHERE episode_id=1")
    d.commit()
    check(summary(lag), {"first_success_step": 100, "steps_to_80pct": 1008})
    # The window is one evaluation round of the run: actor.count x actor.eval_episodes, the
    # overrides.txt beside lane.db over its config.yaml (2 x 10 = 20 here). The last 20 are both
    # rounds: 5 + 10 = 15 -> final 0.75, and 16 of 20 never.
    wide = os.path.join(tmp, "wide")
    os.makedirs(wide)
    open(os.path.join(wide, "config.yaml"), "w").write("actor:\n  eval_every: 1000\n  eval_episodes: 10\n")
    open(os.path.join(wide, "overrides.txt"), "w").write("env.task=stack\nactor.count=2\n")
    make_db(os.path.join(wide, "lane.db"), 10)
    check(summary(os.path.join(wide, "lane.db")), {"final_success": 0.75, "steps_to_80pct": -1, "rounds_to_80pct": -1})
    check(summary(os.path.join(wide, "lane.db"), 10), {"final_success": 1.0, "steps_to_80pct": 1008})
    open(os.path.join(wide, "overrides.txt"), "a").write("actor.eval_episodes=5\n")  # an override wins: 2 x 5
    check(summary(os.path.join(wide, "lane.db")), {"final_success": 1.0, "steps_to_80pct": 1008})
    make_db(os.path.join(tmp, "b.db"), 7)  # never 8 of the last 10; final 7/10
    check(summary(os.path.join(tmp, "b.db")), {"steps_to_80pct": -1, "rounds_to_80pct": -1, "final_success": 0.7})
    # A stopped and resumed run: running time is the two segments (start 1 s .. alive 31 s,
    # resume 100 s .. end 130 s) = 60 s, not the 129 s from start to end; the replay's stored
    # count (evicted steps included) is the run's env steps; the best policy is named.
    seg = os.path.join(tmp, "seg.db")
    make_db(seg, 10)
    d = sqlite3.connect(seg)
    d.execute("DELETE FROM run_events")
    d.executemany("INSERT INTO run_events VALUES(?,?,?)", [(1_000_000, "start", "r"), (31_000_000, "alive", ""),
                  (100_000_000, "resume", "r"), (120_000_000, "alive", ""), (130_000_000, "end", "r")])
    d.execute("CREATE TABLE replay_meta(key TEXT PRIMARY KEY, value INTEGER)")
    d.execute("INSERT INTO replay_meta VALUES('online_ingested', 1500)")
    d.execute("CREATE TABLE best_policy(id INTEGER PRIMARY KEY, policy_version INTEGER, success REAL, episodes INTEGER)")
    d.execute("INSERT INTO best_policy VALUES(1, 17, 0.9, 10)")
    d.commit()
    check(summary(seg), {"wall_s": 60.0, "env_steps": 1500, "best_policy_version": 17, "best_policy_success": 0.9})
    # Killed (no end event): the segment ends at its last alive mark.
    d.execute("DELETE FROM run_events WHERE event='end'")
    d.commit()
    check(summary(seg), {"wall_s": 50.0})
    empty = os.path.join(tmp, "empty.db")
    sqlite3.connect(empty).close()
    check(summary(empty), {"first_success_step": -1, "steps_to_80pct": -1, "rounds_to_80pct": -1, "final_success": -1,
          "train_success": -1, "env_steps": 0, "wall_s": 0, "best_policy_version": -1, "eval_steps": 0})

    # results.py: two seeds of each of two variants -> per-seed rows, the mean rows, the rank test.
    runs = []
    for variant, seed, ok in [("lane", 0, 10), ("lane", 1, 7), ("other", 0, 7), ("other", 1, 7), ("lane_x", 0, 10)]:
        d = os.path.join(tmp, "runs", f"bench-toy-{variant}-s{seed}")
        runs.append(d)
        os.makedirs(d)
        make_db(os.path.join(d, "lane.db"), ok)
    out = os.path.join(tmp, "docs")
    os.makedirs(out)
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "1000", "--out", out] + runs, check=True, stdout=subprocess.DEVNULL)
    text = open(os.path.join(out, "RESULTS.md")).read()
    # Last 5 rounds: lane s0 (5 + 10) / 20 = 0.75, s1 and other (5 + 7) / 20 = 0.60; mean 0.675.
    for line in ["| lane | 0 | 200 | 1008 | 1.00 | 0.75 | 0.50 | 60 |", "| lane | 1 | 200 | -1 | 0.70 | 0.60 | 0.50 | 60 |",
                 "| **lane mean** | 2 seeds | 200 | 1008 (1/2 reached) | **0.85** | 0.68 | 0.50 | 60 |",
                 # Train success all 0.5: U = 4 ties x 1/2 = 2, every split ties too -> p = 1.
                 # Rounds to 80%: lane [2, -1] vs other [-1, -1]: 1 + 1 + 0.5 + 0.5 = 3 of 4; splits
                 # holding lane's 2: U = 3 (3 of 6), others U = 1 -> p = 1/2. Last 5 rounds: lane [0.75,
                 # 0.60] vs other [0.60, 0.60]: 1 + 1 + 0.5 + 0.5 = 3; the 3 splits holding 0.75 give 3 -> 1/2.
                 "- lane vs other: train success: U = 2 of 4, p = 1.000; eval >= 80% in rounds: U = 3 of 4, p = 0.500; "
                 "last 5 rounds: U = 3 of 4, p = 0.500"]:
        assert line in text, f"missing table row: {line}\n{text}"
    # Each run's rounds in %, led by the first round's number and the step it ended at (0.65k).
    for line in ["lane s0           1 @   0.7k:   50  100", "lane s1           1 @   0.7k:   50   70"]:
        assert line in text, f"missing round line: {line}\n{text}"
    # A LaNE variant (lane_*) is compared with lane and with the non-LaNE variants, not ranked as ref
    # against lane; train success all 0.5: lane vs lane_x is 2 ties = 1 of 2.
    assert "- lane vs lane_x: train success: U = 1 of 2" in text, text
    assert "- lane_x vs other: " in text and "- lane_x vs lane:" not in text, text
    assert os.path.exists(os.path.join(out, "results", "toy_curves.png"))
    # The runs are recorded (docs/results/toy_runs.jsonl): a later bench that reruns only lane,
    # with the other variants' run directories gone, keeps their rows, and rows of another budget
    # stay in the record but out of this table.
    record = os.path.join(out, "results", "toy_runs.jsonl")
    assert len(open(record).read().splitlines()) == 5
    for d in runs:
        if "-other-" in d:
            subprocess.run(["rm", "-rf", d], check=True)
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "1000", "--out", out] + [d for d in runs if "-lane-" in d], check=True,
                   stdout=subprocess.DEVNULL)
    again = open(os.path.join(out, "RESULTS.md")).read()
    for line in ["| other | 0 | 200 | -1 | 0.70 | 0.60 | 0.50 | 60 |", "| **lane_x mean** | 1 seeds",
                 "- lane vs other: train success: U = 2 of 4, p = 1.000; eval >= 80% in rounds: U = 3 of 4, p = 0.500; "
                 "last 5 rounds: U = 3 of 4, p = 0.500"]:
        assert line in again, f"lost on a partial rerun: {line}\n{again}"
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "2000", "--out", out], check=True, stdout=subprocess.DEVNULL)
    assert len(open(record).read().splitlines()) == 5
    assert "| other |" not in open(os.path.join(out, "RESULTS.md")).read().split("## toy: 1 demo(s), 2000")[1]
    # Text around a generated block stays when the block is regenerated; a block for a variant list
    # of its own shows only those variants, with its own PNG, and leaves the task's block alone.
    results_md = os.path.join(out, "RESULTS.md")
    open(results_md, "a").write("\nProse written by hand after the blocks.\n")
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "1000", "--out", out, "--variants", "lane,lane_x", "--name", "toy_x"], check=True,
                   stdout=subprocess.DEVNULL)
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "1000", "--out", out], check=True, stdout=subprocess.DEVNULL)
    text = open(results_md).read()
    assert "Prose written by hand after the blocks." in text, text
    assert text.count("<!-- results.py toy 1 demos 1000 steps begin -->") == 1, text
    block = text.split("<!-- results.py toy_x 1 demos 1000 steps begin -->")[1].split("end -->")[0]
    assert "### toy (toy_x): 1 demo(s), 1000 env steps" in block and "| **lane_x mean**" in block, block
    assert "| other |" not in block, block
    assert os.path.exists(os.path.join(out, "results", "toy_x_curves.png"))
    # A section with the block's heading but no markers was written by hand: never overwritten.
    hand = "# Results\n\n## toy: 1 demo(s), 1000 env steps\n\nA table edited by hand.\n"
    open(results_md, "w").write(hand)
    subprocess.run([sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
                    "--steps", "1000", "--out", out], check=True, stdout=subprocess.DEVNULL)
    assert open(results_md).read() == hand
    assert "| **lane mean** |" in open(os.path.join(out, "results", "toy_section.md")).read()
    # --record-only (what `lane bench-learning` does after each run): the record only, no block;
    # --recorded then says which runs a new checkout need not rerun: this budget, final evaluation done.
    out2 = os.path.join(tmp, "docs2")
    os.makedirs(out2)
    unfinished = os.path.join(tmp, "runs", "bench-toy-other-s7")
    os.makedirs(unfinished)
    make_db(os.path.join(unfinished, "lane.db"), 10)
    d = sqlite3.connect(os.path.join(unfinished, "lane.db"))
    d.execute("DELETE FROM episodes WHERE eval=1")
    d.commit()
    args = [sys.executable, os.path.join(root, "scripts", "results.py"), "--task", "toy", "--demos", "1",
            "--steps", "1000", "--out", out2]
    subprocess.run(args + ["--record-only", runs[0], unfinished], check=True, stdout=subprocess.DEVNULL)
    assert not os.path.exists(os.path.join(out2, "RESULTS.md"))
    assert len(open(os.path.join(out2, "results", "toy_runs.jsonl")).read().splitlines()) == 2
    recorded = lambda run, a=args: subprocess.run(a + ["--recorded", run]).returncode
    assert recorded("bench-toy-lane-s0") == 0
    assert recorded("bench-toy-other-s7") == 1  # no final evaluation
    assert recorded("bench-toy-lane-s1") == 1  # never recorded
    assert recorded("bench-toy-lane-s0", [x if x != "1000" else "2000" for x in args]) == 1  # another budget
    # The same run name recorded at another budget (a new campaign reusing bench-<task>-<v>-s<n>)
    # is a row of its own: the older budget's row stays.
    subprocess.run([x if x != "1000" else "2000" for x in args] + ["--record-only", runs[0]], check=True,
                   stdout=subprocess.DEVNULL)
    rows = [json.loads(l) for l in open(os.path.join(out2, "results", "toy_runs.jsonl"))]
    assert sorted((r["run"], r["steps"]) for r in rows if r["run"] == "bench-toy-lane-s0") == \
        [("bench-toy-lane-s0", 1000), ("bench-toy-lane-s0", 2000)], rows
    assert recorded("bench-toy-lane-s0") == 0
print("run summary and results table: ok")
