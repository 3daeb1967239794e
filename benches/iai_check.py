"""Instruction-count check: run each Callgrind benchmark of benches/iai.rs under
Valgrind, print its count against the committed baseline (benches/iai_baseline.json)
and exit non-zero when any count grew by more than the limit (2 %), or a benchmark of
the baseline is missing.

    python benches/iai_check.py            # run, compare, exit 1 on a regression
    python benches/iai_check.py --update   # run and write the baseline (commit it)

Needs Valgrind (Debian's package; `.ci/run` installs it when it is missing). The
benchmarks run in parallel, one Valgrind per core: the counts do not depend on the
load. Counts are exact and repeatable for one binary on one CPU (kind): they change
with the compiler, the dependencies and the instruction set Valgrind reports (the
baseline records the compiler and Valgrind versions and warns when they differ).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
BASELINE = os.path.join(HERE, "iai_baseline.json")
# the counted region of every benchmark (benches/iai.rs)
MEASURED = "*lqgltr_iai_measured*"


def tool_version(cmd: list[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def build() -> str:
    """Build benches/iai.rs (the bench profile) and return the path of its binary."""
    cmd = ["cargo", "bench", "--bench", "iai", "--no-run", "--message-format=json-render-diagnostics"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        sys.stdout.write(proc.stdout)
        sys.stderr.write(proc.stderr)
        sys.exit(f"iai_check: `{' '.join(cmd)}` failed with exit code {proc.returncode}")
    for line in proc.stdout.splitlines():
        msg = json.loads(line) if line.startswith("{") else {}
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == "iai" \
                and msg.get("executable"):
            return msg["executable"]
    sys.exit("iai_check: cargo built no benches/iai.rs binary")


def count(exe: str, name: str) -> int:
    """Instructions inside the counted region of one benchmark, under Callgrind."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "callgrind.out")
        cmd = ["valgrind", "--tool=callgrind", f"--toggle-collect={MEASURED}",
               f"--callgrind-out-file={out}", exe, name]
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        if proc.returncode != 0:
            sys.stderr.write(proc.stderr)
            sys.exit(f"iai_check: {name} failed under Valgrind (exit code {proc.returncode})")
        with open(out) as f:
            for line in f:
                if line.startswith(("summary:", "totals:")):
                    return int(line.split()[1])
    sys.exit(f"iai_check: Callgrind wrote no total for {name}")


def run_benchmarks() -> dict[str, int]:
    exe = build()
    names = subprocess.run([exe, "--list"], capture_output=True, text=True, check=True).stdout.split()
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        return dict(zip(names, pool.map(lambda n: count(exe, n), names)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--update", action="store_true", help="write the baseline from this run")
    ap.add_argument("--limit", type=float, default=2.0, help="allowed growth in percent (default 2)")
    a = ap.parse_args()
    env = {"rustc": tool_version(["rustc", "--version"]), "valgrind": tool_version(["valgrind", "--version"])}
    counts = run_benchmarks()
    if a.update:
        with open(BASELINE, "w") as f:
            json.dump({"environment": env, "instructions": dict(sorted(counts.items()))}, f, indent=1)
            f.write("\n")
        print(f"wrote {os.path.relpath(BASELINE, ROOT)} ({len(counts)} benchmarks)")
        return 0
    with open(BASELINE) as f:
        base = json.load(f)
    if base.get("environment") != env:
        print(f"warning: baseline made with {base.get('environment')}, this run with {env}: "
              "counts may differ for that reason alone")
    ref: dict[str, int] = base["instructions"]
    failed = []
    width = max(len(k) for k in set(ref) | set(counts))
    print(f"{'benchmark':<{width}} {'baseline':>12} {'now':>12} {'change':>8}")
    for k in sorted(set(ref) | set(counts)):
        old, new = ref.get(k), counts.get(k)
        if old is None:
            print(f"{k:<{width}} {'-':>12} {new:>12} {'new':>8}")
            continue
        if new is None:
            print(f"{k:<{width}} {old:>12} {'-':>12} {'MISSING':>8}")
            failed.append(k)
            continue
        ch = 100.0 * (new - old) / old
        flag = "  REGRESSION" if ch > a.limit else ""
        print(f"{k:<{width}} {old:>12} {new:>12} {ch:>+7.2f}%{flag}")
        if ch > a.limit:
            failed.append(k)
    # derived: the filter step and control law = full step − redesign (fixed θ̂)
    for form in ("shift", "delta", "shift_lq", "continuous"):
        s = counts.get(f"controller::controller_step_fixed_theta_x1000::{form}")
        d = counts.get(f"controller::controller_update_design_fixed_theta_x1000::{form}")
        if s is not None and d is not None:
            print(f"(filter step + control law, {form}: {(s - d) / 1000:.0f} instructions per sample)")
    if failed:
        print(f"iai_check: {len(failed)} benchmark(s) above +{a.limit}% or missing: {', '.join(failed)}")
        return 1
    print(f"iai_check: {len(counts)} benchmarks within +{a.limit}% of the baseline")
    return 0


if __name__ == "__main__":
    sys.exit(main())
