#!/usr/bin/env python3
"""Whether two run directories hold the same results: summary.json and
every line of trace.jsonl compared field by field, leaving out the
timing fields (any key containing "time") and what names the run rather
than its results (name, threads, scenario). Exit status 0 when equal.

    scripts/same-output.py OUT_A OUT_B
"""
import json
import sys


def clean(o):
    if isinstance(o, dict):
        return {k: clean(v) for k, v in o.items() if "time" not in k and k not in ("name", "threads", "scenario")}
    if isinstance(o, list):
        return [clean(v) for v in o]
    return o


def load(d):
    with open(d + "/summary.json") as f:
        summary = clean(json.load(f))
    with open(d + "/trace.jsonl") as f:
        trace = [clean(json.loads(line)) for line in f]
    return summary, trace


def main():
    (sa, ta), (sb, tb) = load(sys.argv[1]), load(sys.argv[2])
    differ = sorted(k for k in set(sa) | set(sb) if sa.get(k) != sb.get(k))
    first = next((k for k, (x, y) in enumerate(zip(ta, tb)) if x != y), None)
    if first is None and len(ta) != len(tb):
        first = min(len(ta), len(tb))
    summary = "summary equal" if not differ else "summary differs in " + ", ".join(differ)
    trace = f"trace {len(ta)} and {len(tb)} lines, " + ("equal" if first is None else f"first difference at line {first}")
    print(f"{summary}; {trace}")
    sys.exit(0 if not differ and first is None else 1)

if __name__ == "__main__":
    main()
