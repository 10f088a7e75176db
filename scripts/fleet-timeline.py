#!/usr/bin/env python3
"""Where a fleet tick's time goes, from the timeline of a run.

    SWARMTRACK_FLEET_TIMELINE=DIR swarmtrack fleet launch SCENARIO
    scripts/fleet-timeline.py DIR [DIR ...] [--skip 10]

Every process of the run wrote `DIR/<pid>.txt`, one line per stage of
each tick (`crates/fleet/src/timeline.rs`): stage, agent (`-` for the
world's own), step, wall clock in microseconds. For each step past
`--skip` (the first steps warm up), every stage is taken as its offset
from the world's `tick_start` of that step. The table gives, over the
steps, the median of the first agent to reach a stage and of the last
(the last is what the world waits for), and the median of each agent's
own offset. The last rows are each reply's crossing (an agent's
`replied` to the world's `reply` of it) and the tick's end to the next
tick's start. Several DIRs (one run each, say the runs of a sitting)
pool their steps.
"""

import argparse
import collections
import pathlib
import statistics
import sys

AGENT_STAGES = ["tick_in", "beacons_in", "exchange_started", "first_round", "window_closed", "planned", "replied"]
WORLD_STAGES = ["ticks_sent", "replies_in", "step_end"]


def load(directory):
    """{step: {(stage, agent): micros}}, the first mark of each."""
    steps = collections.defaultdict(dict)
    files = sorted(pathlib.Path(directory).glob("*.txt"))
    if not files:
        sys.exit(f"{directory}: no timeline files (was SWARMTRACK_FLEET_TIMELINE set for the run?)")
    for path in files:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            fields = line.split()
            if len(fields) != 4:
                sys.exit(f"{path}:{number}: expected 'stage agent step micros', got {line!r}")
            stage, agent, step, micros = fields
            who = None if agent == "-" else int(agent)
            steps[int(step)].setdefault((stage, who), int(micros))
    return steps


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="a run's timeline directory")
    parser.add_argument("--skip", type=int, default=10, help="steps left out at the start (default 10)")
    args = parser.parse_args()
    steps = {}
    for run, directory in enumerate(args.dirs):
        steps.update({(run, k): marks for k, marks in load(directory).items()})
    agents = sorted({a for marks in steps.values() for (_, a) in marks if a is not None})
    first, last = collections.defaultdict(list), collections.defaultdict(list)
    own = collections.defaultdict(list)
    used = 0
    for (run, k), marks in sorted(steps.items()):
        t0 = marks.get(("tick_start", None))
        if k < args.skip or t0 is None:
            continue
        used += 1
        for stage in WORLD_STAGES:
            if (stage, None) in marks:
                first[stage].append(marks[(stage, None)] - t0)
        for stage in AGENT_STAGES + ["reply"]:
            offsets = {a: marks[(stage, a)] - t0 for a in agents if (stage, a) in marks}
            if offsets:
                first[stage].append(min(offsets.values()))
                last[stage].append(max(offsets.values()))
            for a, v in offsets.items():
                own[(stage, a)].append(v)
        for a in agents:
            if ("replied", a) in marks and ("reply", a) in marks:
                own[("crossing", a)].append(marks[("reply", a)] - marks[("replied", a)])
        after = steps.get((run, k + 1), {}).get(("tick_start", None))
        if after is not None and ("step_end", None) in marks:
            first["to_next_tick"].append(after - marks[("step_end", None)])
    if not used:
        sys.exit(f"{' '.join(args.dirs)}: no step past --skip {args.skip} with a tick_start")

    def med(values):
        return f"{statistics.median(values):.0f}" if values else "-"

    print(f"{used} steps of {len(args.dirs)} run(s), agents {agents}; microseconds from the world's tick_start, medians over the steps")
    header = ["stage", "first", "last"] + [f"agent {a}" for a in agents]
    rows = []
    order = ["ticks_sent"] + AGENT_STAGES + ["reply", "replies_in", "step_end"]
    for stage in order:
        who = "world" if stage in WORLD_STAGES else ("world, agent's" if stage == "reply" else "agent")
        rows.append([f"{stage} ({who})", med(first[stage]), med(last[stage])] + [med(own[(stage, a)]) for a in agents])
    rows.append(["reply crossing (replied -> reply)", "", ""] + [med(own[("crossing", a)]) for a in agents])
    rows.append(["step_end -> next tick_start", med(first["to_next_tick"]), ""] + [""] * len(agents))
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    for r in [header] + rows:
        print("  ".join(str(c).rjust(w) if i else str(c).ljust(w) for i, (c, w) in enumerate(zip(r, widths))))


if __name__ == "__main__":
    main()
