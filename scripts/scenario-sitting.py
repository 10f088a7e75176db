#!/usr/bin/env python3
"""Whole-run timing of scenario files, alternating, in one sitting.

Two binaries on the same scenarios (old against new):

    scripts/scenario-sitting.py --old BIN_OLD --new BIN_NEW CASE.toml:ROUNDS ...

One binary on two scenarios (for example the same case on one thread and
on two):

    scripts/scenario-sitting.py --bin BIN --pair A.toml B.toml --rounds 12

Each run's figure is its summary's `step_time_median_s`. The order is
swapped every other round; a case's figure is the median over its runs,
and in brackets the median of the rounds' ratios (old/new as a speed-up,
or B/A for a pair). `scripts/scaling-scenarios.sh DIR` writes the
scaling study's cases as scenario files.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def run(binary, scenario, out):
    subprocess.run([binary, "run", scenario, "--out", out], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.json")) as f:
        return json.load(f)["step_time_median_s"]


def fmt(s):
    return f"{s * 1e3:.3f} ms" if s < 0.01 else f"{s * 1e3:.1f} ms"


def alternate(first, second, rounds):
    """Runs the two callables `rounds` times each, swapping their order
    every other round; returns both lists of figures."""
    a, b = [], []
    for r in range(rounds):
        if r % 2 == 0:
            a.append(first())
            b.append(second())
        else:
            b.append(second())
            a.append(first())
    return a, b


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--old")
    p.add_argument("--new")
    p.add_argument("--bin")
    p.add_argument("--pair", nargs=2, metavar=("A", "B"))
    p.add_argument("--rounds", type=int, default=12)
    p.add_argument("cases", nargs="*", help="SCENARIO.toml[:ROUNDS] (with --old and --new)")
    args = p.parse_args()
    out = tempfile.mkdtemp(prefix="scenario-sitting-")
    if args.pair:
        if not args.bin:
            sys.exit("--pair needs --bin")
        sa, sb = args.pair
        a, b = alternate(lambda: run(args.bin, sa, out), lambda: run(args.bin, sb, out), args.rounds)
        ratios = [y / x for x, y in zip(a, b)]
        ma, mb = statistics.median(a), statistics.median(b)
        print(f"{os.path.basename(sa)}: {fmt(ma)}  {os.path.basename(sb)}: {fmt(mb)}  "
              f"B/A {mb / ma:.3f} (pairs {statistics.median(ratios):.3f}, {min(ratios):.3f} to {max(ratios):.3f})")
        return
    if not (args.old and args.new and args.cases):
        sys.exit("give --old, --new and cases, or --bin with --pair")
    print("| case | old | new | speed-up (pairs) |")
    print("| --- | ---: | ---: | ---: |")
    for case in args.cases:
        path, _, rounds = case.partition(":")
        rounds = int(rounds) if rounds else args.rounds
        a, b = alternate(lambda: run(args.old, path, out), lambda: run(args.new, path, out), rounds)
        ratios = [x / y for x, y in zip(a, b)]
        ma, mb = statistics.median(a), statistics.median(b)
        print(f"| {os.path.basename(path)} | {fmt(ma)} | {fmt(mb)} | {ma / mb:.2f} ({statistics.median(ratios):.2f}) |",
              flush=True)


if __name__ == "__main__":
    main()
