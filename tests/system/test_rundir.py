#!/usr/bin/python3
"""scripts/rundir.py (the run directory lane train makes and resumes, the config fingerprint) and
scripts/results.py --current / --check (the first screen of RESULTS.md), with the real services'
--check-config / --print-config. Needs LANE_BIN."""
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile

root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
bin_dir = os.environ["LANE_BIN"]
sys.path.insert(0, os.path.join(root, "scripts"))
import rundir  # noqa: E402

py = "/usr/bin/python3"


def prepare(tmp, *args):
    out = subprocess.run([py, os.path.join(root, "scripts", "rundir.py"), "prepare", "--root", tmp, "--bin", bin_dir,
                          "--", *args], capture_output=True, text=True)
    vals = {}
    for line in out.stdout.splitlines():
        if line.startswith("unset "):
            continue
        k, _, v = line.removeprefix("export ").partition("=")
        if not v.startswith("("):
            vals[k] = shlex.split(v)[0] if v else ""
    return out.returncode, vals, out.stderr.strip()


def fp(config, *sets):
    return rundir.fingerprint(bin_dir, ["--config", config] + [x for s in sets for x in ("--set", s)])


with tempfile.TemporaryDirectory() as tmp:
    os.makedirs(os.path.join(tmp, "configs"))
    shutil.copy(os.path.join(root, "configs", "reach.yaml"), os.path.join(tmp, "configs"))
    # A new run: the files, the order of overrides.txt, train.args written once accepted.
    rc, v, err = prepare(tmp, "--task", "reach", "--steps", "300", "--seed", "4", "--name", "r1", "--set",
                         "security.auth=false", "--set", "learner.utd=2")
    assert rc == 0, err
    run = os.path.join(tmp, "runs", "r1")
    assert v["RUN"] == run and v["EVENT"] == "start" and v["STEPS"] == "300" and v["MONITOR_AUTH"] == "--no-auth", v
    sets = rundir.overrides(run)
    assert sets[:4] == ["env.task=reach", "run.seed=4", "actor.count=2", "run.steps=300"], sets
    assert sets[4].startswith("security.run_id=") and len(sets[4]) == len("security.run_id=") + 32, sets
    assert sets[5:] == ["security.auth=false", "learner.utd=2"], sets
    assert rundir.train_args(run) == {"task": "reach", "demos": "1", "demos_from": "", "actors": "2", "seed": "4"}
    # The same name again is refused; a bad key leaves no train.args, so the run can be made again.
    assert prepare(tmp, "--task", "reach", "--name", "r1")[0] == 2
    rc, _, err = prepare(tmp, "--task", "reach", "--name", "bad", "--set", "learner.utdd=1")
    assert rc == 2 and "learner.utdd" in err, err
    assert not os.path.exists(os.path.join(tmp, "runs", "bad", "train.args"))
    for args, msg in [(["--task", "reach", "--demos", "x"], "--demos must be a number"),
                      (["--task", "nope"], "no configs/nope.yaml"), (["--bogus"], "unknown argument '--bogus'"),
                      (["--task", "reach", "--actors", "0"], "needs --set actor.count=N"),
                      (["--task", "reach", "--hub", "host"], "--hub must be ADDR:PORT"),
                      (["--task", "reach", "--dem", "3"], "unknown argument '--dem'")]:
        rc, _, err = prepare(tmp, *args)
        assert rc == 2 and msg in err and err.startswith("lane: ") and "\n" not in err, (args, err)
    # A key made once, mode 0600, when auth is on and the config names none.
    rc, v, err = prepare(tmp, "--task", "reach", "--name", "r2")
    assert rc == 0 and v["MONITOR_AUTH"] == "" and v["LANE_KEY_FILE"] == os.path.join(tmp, "runs", "r2", "lane.key"), (v, err)
    assert os.stat(v["LANE_KEY_FILE"]).st_mode & 0o777 == 0o600
    assert v["LANE_RUN_ID"] == rundir.overrides(os.path.join(tmp, "runs", "r2"))[4].split("=")[1]
    # A resume: the run's settings are kept, a differing one refused; its --sets are appended.
    open(os.path.join(run, "lane.db"), "w").close()
    for args, msg in [(["--seed", "5"], "--seed 5 differs from the run's 4"),
                      (["--steps", "400"], "--steps 400 differs from the run's 300"),
                      (["--set", "novalue"], "is not key=value")]:
        rc, _, err = prepare(tmp, "--resume", run, *args)
        assert rc == 2 and msg in err, (args, err)
    rc, v, err = prepare(tmp, "--resume", run, "--seed", "4", "--set", "run.steps=500")
    assert rc == 0 and v["EVENT"] == "resume" and v["STEPS"] == "500" and v["SEED"] == "4", (v, err)
    assert rundir.overrides(run)[-1] == "run.steps=500" and not os.path.exists(os.path.join(run, "overrides.next"))
    assert rundir.limited_url("udpm://239.255.76.67:7667?ttl=0") == \
        "udpm://239.255.76.67:7667?ttl=0&max_message_size=2M&max_queue_bytes=64M"
    assert rundir.limited_url("tcpq://127.0.0.1:5000") == "tcpq://127.0.0.1:5000?max_message_size=2M"

    # The fingerprint: the same for what only names the run, another for a learning key; the
    # run directory's equals its config's.
    reach = os.path.join(root, "configs", "reach.yaml")
    base = fp(reach, "env.task=reach", "run.seed=0")
    assert len(base) == 12 and all(c in "0123456789abcdef" for c in base)
    assert fp(reach, "env.task=reach", "run.seed=3", "security.run_id=ab", "actor.video_dir=/x") == base
    assert fp(reach, "env.task=reach", "run.seed=0", "learner.bf16=false") != base
    assert fp(reach, "env.task=reach", "learner.utd=1") == base  # reach's utd is 1: a --set of a value changes nothing
    assert rundir.fingerprint(bin_dir, rundir.config_args(run)) == fp(
        os.path.join(run, "config.yaml"), *[s for s in rundir.overrides(run)])

    # A key listed in configs/fingerprint_neutral.txt at its value is left out (added later at the
    # value that changes nothing), at another value it counts.
    assert rundir.neutral_keys() is not None  # the shipped file parses
    real = rundir.neutral_keys
    rundir.neutral_keys = lambda: {"learner.utd": "1"}
    args = ["--config", reach, "--set", "env.task=reach"]
    assert "learner.utd" not in rundir.resolved_config(bin_dir, args)
    assert rundir.resolved_config(bin_dir, args + ["--set", "learner.utd=2"])["learner.utd"] == "2"
    rundir.neutral_keys = real

    # results.py --current / --check on a record: a row of today's reach/lane configuration is
    # current, one of another fingerprint is history; the summary may cite only current ones.
    docs = os.path.join(tmp, "docs")
    os.makedirs(os.path.join(docs, "results"))
    today = fp(reach, "env.task=reach", "run.seed=0", "actor.count=2", "run.steps=2000")
    summ = lambda ts, r: {"train_success": ts, "rounds_to_80pct": r, "final_success": 1.0, "wall_s": 200.0,
                          "first_success_step": 100, "steps_to_80pct": 300}
    rows = [{"run": f"bench-reach-{v}-s{s}", "variant": v, "seed": s, "demos": 1, "steps": 2000, "curve": None,
             "summary": summ(ts, r), "fingerprint": f, "commits": ["abc"]}
            for v, s, ts, r, f in [("lane", 0, 0.8, 1, today), ("lane", 1, 0.6, 2, today),
                                   ("lane", 2, 0.1, 9, "0123456789ab"), ("alpha1", 0, 0.5, 2, None)]]
    with open(os.path.join(docs, "results", "reach_runs.jsonl"), "w") as f:
        f.write("".join(json.dumps(r) + "\n" for r in rows))
    results_md = os.path.join(docs, "RESULTS.md")
    open(results_md, "w").write("# Results\n\n## Summary\n\n<!-- summary begin -->\n- lane: fp:%s\n"
                                "<!-- summary end -->\n\n## Old\n" % today)
    results = [py, os.path.join(root, "scripts", "results.py"), "--out", docs, "--bin", bin_dir]
    check = lambda: subprocess.run(results + ["--check"], capture_output=True, text=True)
    assert check().returncode == 1  # no table yet
    subprocess.run(results + ["--current"], check=True, stdout=subprocess.DEVNULL)
    text = open(results_md).read()
    assert text.index("## Current results") < text.index("## Summary"), text
    row = f"| reach | 1 | 2000 | lane | fp:{today} | 0,1 | **0.700** (0.80 0.60) | 1 2 | 1.00 | 200 | abc |"
    assert row in text, text
    assert "0.10" not in text and "| alpha1 |" not in text and "reach 2." in text, text  # the two history rows
    assert check().returncode == 0, check().stderr
    # A stale citation, or a table that is not what the record gives, fails the check.
    open(results_md, "w").write(text.replace(f"fp:{today}\n", f"fp:{today}, fp:0123456789ab\n"))
    r = check()
    assert r.returncode == 1 and "cites fp:0123456789ab" in r.stderr, r.stderr
    open(results_md, "w").write(text.replace("**0.700**", "**0.750**"))
    r = check()
    assert r.returncode == 1 and "current table is not" in r.stderr, r.stderr
print("rundir and the current results table: ok")
