#!/usr/bin/python3
"""Whole-system learning throughput (issue 27), JSON lines on stdout (CONVENTIONS.md).

A real run of `lane train` (default: lift20, the 20 Hz lift of every earlier system figure, 5 demos, configs/lift20.yaml, 3,000 env steps, seed 0),
sampled every 0.5 s through /proc, and its figures:
  system_env_steps_per_s  online env steps / wall time from the first online record to the last
  system_updates_per_s    the learner's SAC updates over the same time
  cpu_s_per_1k_steps      CPU seconds (user + system) each role used per 1,000 online env steps,
                          one line per role (learner, embedder, replay, actors, monitor, other);
                          busy_cores = the role's CPU seconds / the stepping wall time
  embedder_iters          the embedder's gradient steps over the run (its rounds stop at a plateau,
                          so its work varies from run to run), with its CPU ms per step
  top_function            with --perf: `perf record -a` over the whole run, each role's functions
                          with their share of the role's samples and CPU-s per 1,000 env steps
                          (the role's cpu_s_per_1k_steps times that share), the top --perf-top
The baseline in the same run: lane-bench-learner's pure update rate on this build (the learner's
networks and batch with nothing else on the bus), the upper bound of updates/s at utd 1.
Run it inside a private network namespace (scripts/bench system does), on a quiet machine.
  bench_system.py [--task lift20] [--demos 5] [--steps 3000] [--config configs/lift20.yaml]
                  [--seed 0] [--keep] [--set k=v]... [--perf FILE [--perf-top 12]]
"""
import argparse
import json
import os
import re
import sqlite3
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ROLES = {"lane-learner": "learner", "lane-embedder": "embedder", "lane-replay": "replay", "lane-actor": "actors",
         "lane-monitor": "monitor"}
TICK = os.sysconf("SC_CLK_TCK")


def emit(name, value, unit, **extra):
    print(json.dumps({"bench": "system", "name": name, "value": round(value, 3), "unit": unit, **extra}), flush=True)


def run_processes(marker):
    """pid -> (role, cpu seconds so far) of every process whose command line holds marker."""
    out = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/cmdline", "rb") as f:
                argv = f.read().split(b"\0")
            if marker not in b" ".join(argv):
                continue
            with open(f"/proc/{d}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # exited meanwhile
        exe = os.path.basename(argv[0].decode(errors="replace"))
        cpu = (int(fields[11]) + int(fields[12])) / TICK  # utime + stime (stat fields 14, 15)
        out[int(d)] = (ROLES.get(exe, "other"), cpu)
    return out


def perf_top(path, top):
    """[(role, function, share of the role's samples)], each role's `top` functions, from `perf report`
    grouped by command and symbol (threads carry their process's name)."""
    p = subprocess.run(["perf", "report", "-i", path, "--stdio", "--no-children", "--sort", "comm,sym",
                        "--percent-limit", "0.01", "-q"], capture_output=True, text=True, check=True)
    rows = {}  # role -> {function: percent of all samples}
    for line in p.stdout.splitlines():
        m = re.match(r"\s*([\d.]+)%\s+(\S+)\s+\[[.k]\]\s+(.*\S)", line)
        if not m:
            continue
        role = ROLES.get(m.group(2), None)
        if role is None:
            continue
        fn = rows.setdefault(role, {})
        fn[m.group(3)] = fn.get(m.group(3), 0.0) + float(m.group(1))
    out = []
    for role, fns in rows.items():
        total = sum(fns.values())
        for f, pct in sorted(fns.items(), key=lambda kv: -kv[1])[:top]:
            out.append((role, f, pct / total))
    return out


def learner_baseline(bin_dir, layernorm):
    args = [os.path.join(bin_dir, "lane-bench-learner"), "--updates", "30", "--rounds", "2"]
    if layernorm:
        args.append("--critic-layernorm")
    p = subprocess.run(args, capture_output=True, text=True, check=True)
    pure = -1
    for line in p.stdout.splitlines():
        print(line, flush=True)
        try:
            j = json.loads(line)
        except ValueError:
            continue
        if j.get("name") == "pure_update_ms" and j.get("value", 0) > 0:
            pure = 1000.0 / j["value"]
    return pure


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="lift20")
    ap.add_argument("--demos", type=int, default=5)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--config", default=os.path.join(ROOT, "configs", "lift20.yaml"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], help="config override passed to lane train")
    ap.add_argument("--keep", action="store_true", help="keep the run directory")
    ap.add_argument("--perf", metavar="FILE", help="profile the whole machine during the run into FILE (perf record -a)")
    ap.add_argument("--perf-top", type=int, default=12, help="functions per role to print with --perf")
    a = ap.parse_args()
    bin_dir = os.environ.get("LANE_BIN", os.path.join(ROOT, "build", "bin"))
    layernorm = "critic_layernorm: true" in open(a.config).read()
    pure = learner_baseline(bin_dir, layernorm)

    name = f"bench-system-{os.getpid()}"
    run = os.path.join(ROOT, "runs", name)
    cmd = [os.path.join(ROOT, "scripts", "lane"), "train", "--task", a.task, "--demos", str(a.demos), "--steps",
           str(a.steps), "--config", a.config, "--seed", str(a.seed), "--name", name]
    for s in a.set:
        cmd += ["--set", s]
    os.makedirs(os.path.join(ROOT, "runs"), exist_ok=True)
    err = open(os.path.join(ROOT, "runs", name + ".err"), "w")
    train = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    perf = subprocess.Popen(["perf", "record", "-F", "499", "-a", "-q", "-o", a.perf], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL) if a.perf else None
    marker = f"runs/{name}/".encode()
    cpu = {}  # pid -> (role, last cpu seconds seen)
    t0 = time.time()
    while train.poll() is None:
        cpu.update(run_processes(marker))
        time.sleep(0.5)
        if time.time() - t0 > 6 * 3600:
            train.kill()
            sys.exit("bench_system: the run took more than 6 hours")
    if perf:
        perf.send_signal(2)  # SIGINT: perf writes its file and exits
        perf.wait()
    if train.returncode != 0:
        sys.exit(f"bench_system: lane train failed ({train.returncode}); see runs/{name}.err and {run}/logs")
    db = sqlite3.connect(os.path.join(run, "lane.db"))
    n, t_first, t_last = db.execute("SELECT SUM(step > 0), MIN(utime), MAX(utime) FROM records WHERE is_demo = 0").fetchone()
    wall = (t_last - t_first) / 1e6
    updates = db.execute("SELECT MAX(updates) FROM learner_metrics").fetchone()[0] or 0
    cfg = {"task": a.task, "demos": a.demos, "steps": n, "config": os.path.relpath(a.config, ROOT), "seed": a.seed,
           "sets": a.set}
    emit("system_env_steps_per_s", n / wall, "steps/s", **cfg)
    emit("system_updates_per_s", updates / wall, "updates/s", updates=updates, pure_updates_per_s=pure,
         fraction_of_pure=round(updates / wall / pure, 3) if pure > 0 else -1)
    by_role = {}
    for role, c in cpu.values():
        by_role[role] = by_role.get(role, 0.0) + c
    for role in ["learner", "embedder", "replay", "actors", "monitor", "other"]:
        c = by_role.get(role, 0.0)
        emit("cpu_s_per_1k_steps", 1000 * c / n, "cpu-s", role=role, busy_cores=round(c / wall, 3))
    emit("cpu_s_per_1k_steps", 1000 * sum(by_role.values()) / n, "cpu-s", role="all",
         busy_cores=round(sum(by_role.values()) / wall, 3))
    if perf:
        for role, fn, share in perf_top(a.perf, a.perf_top):
            emit("top_function", 1000 * by_role.get(role, 0.0) * share / n, "cpu-s", role=role, function=fn,
                 share_of_role=round(share, 4))
    # The embedder's work varies between runs (each round stops when its reconstruction plateaus):
    # its gradient steps, to tell a change of speed from a change of work.
    iters = 0
    try:
        with open(os.path.join(run, "logs", "embedder.log")) as f:
            iters = sum(int(m.group(1)) for m in re.finditer(r"model \d+: (\d+) iters", f.read()))
    except OSError:
        pass
    c = by_role.get("embedder", 0.0)
    emit("embedder_iters", iters, "steps", cpu_ms_per_iter=round(1000 * c / iters, 2) if iters else -1)
    err.close()
    if not a.keep:
        subprocess.run(["rm", "-rf", run, os.path.join(ROOT, "runs", name + ".err")], check=False)


if __name__ == "__main__":
    main()
