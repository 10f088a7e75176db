"""What the Python environment adds to the Rust closed-loop step.

Table 9.1's slow quadrotor gossip scenario (10 agents, 100 targets) for
1,000 steps, measured in one run of this script:

- the Rust step: each record's own `step_time_s` (timed inside Rust, from
  events to the targets moved) of a `swarmtrack.Simulation` run;
- the environment's step: `env.step(policy(obs))` of the PettingZoo
  `TrackingEnv` with the baseline policy, timed around the call in Python
  (the policy, the actions' conversion, the Rust step, the observations,
  rewards and infos as dicts).

Prints both medians and their difference, the environment's overhead.

    python python/examples/bench_env.py [--steps N] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import time

import swarmtrack as st
from swarmtrack.env import BaselinePolicy, TrackingEnv

SCENARIO = "table-9-1-slow-quadrotor-gossip"


def rust_steps(steps: int) -> list[float]:
    scenario = st.scenario(SCENARIO)
    scenario["steps"] = steps
    _, records = st.Simulation(scenario).run(records=True)
    return [float(r["step_time_s"]) for r in records]


def env_steps(steps: int) -> list[float]:
    env = TrackingEnv(SCENARIO, horizon=steps)
    policy = BaselinePolicy(env)
    obs, _ = env.reset()
    times = []
    clock = time.perf_counter
    while env.agents:
        t0 = clock()
        obs, _, _, _, _ = env.step(policy(obs))
        times.append(clock() - t0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=3, help="alternating passes of each")
    args = parser.parse_args()
    rust: list[float] = []
    env: list[float] = []
    for _ in range(args.repeats):
        rust_steps(50)  # warm
        rust.append(statistics.median(rust_steps(args.steps)))
        env.append(statistics.median(env_steps(args.steps)))
    r, e = statistics.median(rust), statistics.median(env)
    print(f"scenario {SCENARIO}, {args.steps} steps, median of {args.repeats} passes' medians")
    print(f"rust closed-loop step  {r * 1e6:8.1f} us   (passes: {', '.join(f'{x * 1e6:.1f}' for x in rust)})")
    print(f"environment step       {e * 1e6:8.1f} us   (passes: {', '.join(f'{x * 1e6:.1f}' for x in env)})")
    print(f"overhead               {(e - r) * 1e6:8.1f} us")


if __name__ == "__main__":
    main()
