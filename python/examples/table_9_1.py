"""Table 9.1 from Python: the quadrotor runs of the thesis's Chapter 9 (three
target speeds under central Lloyd, synchronous and gossip assignment), each
scenario as `swarmtrack run` runs it, with the mean and stationary cost of
each, and the cost against the step plotted when matplotlib is installed.

    python python/examples/table_9_1.py [--out DIR] [--steps N]

Nothing is trained: this is the thesis's own controller.
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
from typing import Any

import swarmtrack as st

SPEEDS = ["static", "slow", "fast"]
ALGORITHMS = ["lloyd", "sync", "gossip"]


def run_all(steps: int | None) -> dict[tuple[str, str], tuple[dict[str, Any], list[float]]]:
    """Every run of the table: its summary and its cost per step."""
    out: dict[tuple[str, str], tuple[dict[str, Any], list[float]]] = {}
    for speed in SPEEDS:
        for algorithm in ALGORITHMS:
            scenario = st.scenario(f"table-9-1-{speed}-quadrotor-{algorithm}")
            if steps is not None:
                scenario["steps"] = steps
            summary, records = st.Simulation(scenario).run(records=True)
            out[(speed, algorithm)] = (summary, [float(r["cost"]) for r in records])
    return out


def plot(runs: dict[tuple[str, str], tuple[dict[str, Any], list[float]]], path: pathlib.Path) -> bool:
    """The cost against k, one panel per speed; False without matplotlib."""
    if importlib.util.find_spec("matplotlib") is None:
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SPEEDS), figsize=(12, 3.5), sharey=True)
    for ax, speed in zip(axes, SPEEDS):
        for algorithm in ALGORITHMS:
            ax.plot(runs[(speed, algorithm)][1], label=algorithm)
        ax.set_title(f"{speed} targets")
        ax.set_xlabel("step k")
    axes[0].set_ylabel("cost J-bar (2.8)")
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path)
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/python-table-9-1"))
    parser.add_argument("--steps", type=int, default=None, help="steps per run (default: the scenarios')")
    args = parser.parse_args()
    runs = run_all(args.steps)
    print(f"{'speed':<8}{'algorithm':<10}{'mean cost':>14}{'stationary':>14}")
    for (speed, algorithm), (summary, _) in runs.items():
        print(f"{speed:<8}{algorithm:<10}{summary['mean_cost']:>14.1f}{summary['stationary_cost']:>14.1f}")
    args.out.mkdir(parents=True, exist_ok=True)
    figure = args.out / "cost.png"
    if plot(runs, figure):
        print(f"wrote {figure}")
    else:
        print("matplotlib is not installed: no figure")


if __name__ == "__main__":
    main()
