#!/usr/bin/env python3
"""Runs every scenario in scenarios/ with two swarmtrack binaries and
compares what they write.

    scripts/same-results.py OLD_BINARY NEW_BINARY [--out DIR] [--steps K]

For each scenario both binaries run `swarmtrack run SCENARIO --out DIR/...`;
then summary.json and every line of trace.jsonl are compared field by
field, numbers exactly. Timing fields differ from run to run and are left
out; the trace's `events` changed format in the open-framework redesign
(English sentences -> JSON objects), so of them only the number per step
is compared, and only when one side is in the old format. Fields that only
one side writes are listed (a field added by the new binary is expected;
one it dropped is a failure). A scenario the old binary refuses for an
unknown field is new: it runs with the new binary only and is skipped.
Exit status 0 when every scenario matches.
"""

import argparse
import json
import pathlib
import subprocess
import sys

TIMING = {
    "step_time_s",
    "tp_solve_time_s",
    "tp_solve_time_total_s",
    "wall_time_s",
    "tp_solve_time_median_s",
    "step_time_median_s",
    "phase_times_s",
    "phase_time_medians_s",
}


def run(binary, scenario, out, steps):
    cmd = [binary, "run", str(scenario), "--out", str(out)]
    if steps is not None:
        cmd += ["--steps", str(steps)]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}: {p.stderr.strip()}")


def compare(old, new, where, problems, added):
    if isinstance(old, dict) and isinstance(new, dict):
        for key in old:
            if key in TIMING:
                continue
            if key not in new:
                problems.append(f"{where}.{key}: missing in the new output")
                continue
            if key == "events":
                old_strings = all(isinstance(e, str) for e in old[key])
                if old_strings or any(isinstance(e, str) for e in new[key]):
                    if len(old[key]) != len(new[key]):
                        problems.append(f"{where}.events: {len(old[key])} against {len(new[key])}")
                    continue
            compare(old[key], new[key], f"{where}.{key}", problems, added)
        for key in new:
            if key not in old and key not in TIMING:
                added.add(key)
        return
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            problems.append(f"{where}: length {len(old)} against {len(new)}")
            return
        for i, (a, b) in enumerate(zip(old, new)):
            compare(a, b, f"{where}[{i}]", problems, added)
        return
    if old != new:
        problems.append(f"{where}: {old!r} against {new!r}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--out", default="/tmp/swarmtrack-same-results")
    ap.add_argument("--steps", type=int)
    ap.add_argument("--scenarios", default=str(pathlib.Path(__file__).resolve().parent.parent / "scenarios"))
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    failed = 0
    scenarios = sorted(pathlib.Path(args.scenarios).glob("*.toml"))
    new_only = 0
    for s in scenarios:
        dirs = {}
        try:
            for side, binary in (("old", args.old), ("new", args.new)):
                d = out / side / s.stem
                run(binary, s, d, args.steps)
                dirs[side] = d
        except RuntimeError as e:
            # a scenario only the new binary can read (a field it added)
            if "old" not in dirs and "unknown field" in str(e):
                run(args.new, s, out / "new" / s.stem, args.steps)
                print(f"{s.stem}: new (the old binary cannot read it), skipped")
                new_only += 1
                continue
            raise
        problems, added = [], set()
        a = json.loads((dirs["old"] / "summary.json").read_text())
        b = json.loads((dirs["new"] / "summary.json").read_text())
        compare(a, b, "summary", problems, added)
        old_lines = (dirs["old"] / "trace.jsonl").read_text().splitlines()
        new_lines = (dirs["new"] / "trace.jsonl").read_text().splitlines()
        if len(old_lines) != len(new_lines):
            problems.append(f"trace: {len(old_lines)} steps against {len(new_lines)}")
        for k, (x, y) in enumerate(zip(old_lines, new_lines)):
            compare(json.loads(x), json.loads(y), f"trace[{k}]", problems, added)
        verdict = "same" if not problems else f"DIFFERENT ({len(problems)} fields)"
        extra = f"; new fields: {', '.join(sorted(added))}" if added else ""
        print(f"{s.stem}: {len(old_lines)} steps, {verdict}{extra}")
        for p in problems[:5]:
            print(f"    {p}")
        failed += bool(problems)
    compared = len(scenarios) - new_only
    print(f"{compared - failed} of {compared} scenarios the same ({new_only} new)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
