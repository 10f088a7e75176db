#!/usr/bin/env python3
"""Compares two builds' criterion benchmarks one benchmark at a time.

    scripts/paired-criterion.py OLD_DIR NEW_DIR [--rounds R] [--warm-up S]
        [--measure S] [--cpu N] [--filter TEXT] [--out FILE]

OLD_DIR and NEW_DIR hold the bench executables of the two builds, named
after their bench target (`tp_quadrotor`, `closed_loop_step`,
`solver_comparison`: copy them from target/release/deps/ after
`cargo bench --no-run`; a target missing from either is skipped). For every benchmark both builds list, the two
executables run that benchmark alone (`--exact`), alternating
old, new, new, old, ... for R rounds, each run a fresh process with its
own warm-up; the ratio new/old of every adjacent pair is taken, and the
benchmark's figure is the median of those ratios. Pairs seconds apart see
the same machine, so a drift over minutes, which made whole-binary
sittings inconclusive here, cancels out of each ratio.

Prints one line per benchmark (both medians of criterion's estimates and
the median pair ratio) and writes them as JSON to FILE when given. With
`--cpu N` every run is pinned to CPU N (taskset).
"""

import argparse
import json
import re
import statistics
import subprocess
import sys
from pathlib import Path

TARGETS = ["tp_quadrotor", "closed_loop_step", "solver_comparison"]
UNITS = {"ps": 1e-12, "ns": 1e-9, "µs": 1e-6, "us": 1e-6, "ms": 1e-3, "s": 1.0}
TIME = re.compile(r"time:\s+\[\S+ \S+ (\S+) (\S+) \S+ \S+\]")


def listed(exe: Path) -> list[str]:
    out = subprocess.run([str(exe), "--bench", "--list"], capture_output=True, text=True, check=True).stdout
    return [line.rsplit(": ", 1)[0] for line in out.splitlines() if line.endswith(": benchmark")]


def measure(exe: Path, name: str, args: argparse.Namespace) -> float:
    cmd = [
        str(exe),
        "--bench",
        "--exact",
        name,
        "--warm-up-time",
        str(args.warm_up),
        "--measurement-time",
        str(args.measure),
        "--noplot",
        "--discard-baseline",
    ]
    if args.cpu is not None:
        cmd = ["taskset", "-c", str(args.cpu), *cmd]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    m = TIME.search(out)
    if m is None:
        raise RuntimeError(f"no estimate for {name} in:\n{out}")
    return float(m.group(1)) * UNITS[m.group(2)]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--rounds", type=int, default=3, help="old/new pairs per benchmark, in ABBA order")
    p.add_argument("--warm-up", type=float, default=0.5)
    p.add_argument("--measure", type=float, default=1.5)
    p.add_argument("--cpu", type=int, default=None)
    p.add_argument("--filter", default="")
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    rows = []
    for target in TARGETS:
        old_exe, new_exe = args.old / target, args.new / target
        if not (old_exe.exists() and new_exe.exists()):
            # a sitting of some targets only: copy just those
            print(f"{target}: not in both directories, skipped", file=sys.stderr)
            continue
        names = [n for n in listed(old_exe) if n in set(listed(new_exe)) and args.filter in n]
        for name in names:
            old, new, ratios = [], [], []
            for r in range(args.rounds):
                # ABBA: the order flips every round
                if r % 2 == 0:
                    a = measure(old_exe, name, args)
                    b = measure(new_exe, name, args)
                else:
                    b = measure(new_exe, name, args)
                    a = measure(old_exe, name, args)
                old.append(a)
                new.append(b)
                ratios.append(b / a)
            row = {
                "benchmark": name,
                "old_s": statistics.median(old),
                "new_s": statistics.median(new),
                "ratio": statistics.median(ratios),
                "ratios": ratios,
            }
            rows.append(row)
            print(
                f"{name:<55} old {row['old_s'] * 1e6:11.2f} us  new {row['new_s'] * 1e6:11.2f} us  "
                f"ratio {row['ratio']:.3f}  ({', '.join(f'{x:.3f}' for x in ratios)})",
                flush=True,
            )
    within = sum(1 for r in rows if r["ratio"] <= 1.10)
    print(f"{within} of {len(rows)} benchmarks within 10 % (median pair ratio <= 1.10)")
    if args.out is not None:
        args.out.write_text(json.dumps(rows, indent=1))
    return 0 if within == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
