"""Shared helpers: the repository, and `swarmtrack` the command (built by
cargo from this workspace) to compare the package against."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
from typing import Any

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    """Runs `swarmtrack ARGS`: the executable SWARMTRACK_BIN names when set
    (`make test` passes the one its `cargo test` built), else through
    `cargo run`, which builds it when stale."""
    exe = os.environ.get("SWARMTRACK_BIN")
    command = [exe] if exe else ["cargo", "run", "--quiet", "--bin", "swarmtrack", "--"]
    return subprocess.run(
        [*command, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )


def cli_run(scenario: str, out: pathlib.Path, *extra: str) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """`swarmtrack run` of a scenario file: its summary and trace."""
    done = cli("run", str(ROOT / "scenarios" / f"{scenario}.toml"), "--out", str(out), *extra)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    trace = [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines() if line.strip()]
    return summary, trace


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT
