#!/usr/bin/python3
"""One JSON line describing where and how a run (segment) was made, for runs/<name>/provenance.jsonl:
the event (start / resume), the time, the exact command, the git commit and whether the tree (outside docs/) was
dirty, the build type and compiler (the build's CMakeCache.txt) and compile flags (compile_commands.json), the host's CPU model,
core count and kernel, and with --run the run's config fingerprint (scripts/rundir.py: the same
fingerprint, the same resolved configuration).
Usage: provenance.py --event start --build build [--run runs/<name>] -- <command...>"""
import argparse
import json
import os
import platform
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rundir  # noqa: E402


def git(*args):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def cmake_cache(build):
    keys = {"CMAKE_BUILD_TYPE": "build_type", "CMAKE_CXX_COMPILER": "compiler"}
    out = {v: None for v in keys.values()}
    try:
        for line in open(os.path.join(build, "CMakeCache.txt")):
            name, _, value = line.rstrip("\n").partition("=")
            name = name.split(":")[0]
            if name in keys:
                out[keys[name]] = value
    except OSError:
        pass
    # The flags of one real compile command (compile_commands.json): optimization, SIMD, warnings.
    out["compile_flags"] = None
    try:
        cmd = json.load(open(os.path.join(build, "compile_commands.json")))[0]["command"].split()
        out["compile_flags"] = " ".join(f for f in cmd[1:] if f.startswith(("-O", "-m", "-f", "-std", "-D", "-g"))
                                        and not f.startswith("-MF"))
    except (OSError, ValueError, IndexError, KeyError):
        pass
    if out["compiler"]:
        try:
            out["compiler_version"] = subprocess.run([out["compiler"], "--version"], capture_output=True,
                                                     text=True).stdout.splitlines()[0]
        except (OSError, IndexError):
            out["compiler_version"] = None
    return out


def cpu_model():
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--event", required=True)
    ap.add_argument("--build", required=True)
    ap.add_argument("--run", help="the run directory: its config fingerprint is recorded")
    ap.add_argument("command", nargs="*")
    a = ap.parse_args()
    fp = None
    if a.run:
        try:
            fp = rundir.fingerprint(os.path.join(a.build, "bin"), rundir.config_args(a.run))
        except (rundir.Refusal, OSError) as e:
            print(f"provenance.py: no config fingerprint: {e}", file=sys.stderr)
    # Dirty: tracked changes outside docs/ (a bench rewrites docs/RESULTS.md and its record as it runs).
    status = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)docs")
    p = {"event": a.event, "utime": int(time.time() * 1e6), "command": a.command,
         "cwd": os.getcwd(), "git_commit": git("rev-parse", "HEAD"),
         "git_dirty": None if status is None else bool(status),
         **cmake_cache(a.build), "cpu_model": cpu_model(), "cores": os.cpu_count(),
         "host": platform.node(), "kernel": platform.release(),
         "config_fingerprint": fp}
    print(json.dumps(p, sort_keys=True))


if __name__ == "__main__":
    main()
