"""The package's API: scenarios, simulations, records, solve, errors."""

from __future__ import annotations

import json
import pathlib
import re
import threading

import numpy as np
import pytest

import swarmtrack as st
from conftest import ROOT, cli, cli_run

SCENARIO = "table-9-1-slow-quadrotor-sync"


def test_version_is_the_workspace_version() -> None:
    text = (ROOT / "Cargo.toml").read_text()
    workspace = re.search(r"\[workspace\.package\]\s*\nversion = \"([^\"]+)\"", text)
    assert workspace is not None
    assert st.__version__ == workspace.group(1)


def test_a_scenario_from_a_path_a_text_a_dict_and_the_library_is_the_same() -> None:
    path = ROOT / "scenarios" / f"{SCENARIO}.toml"
    by_path = st.Scenario(path)
    by_str_path = st.Scenario(str(path))
    by_text = st.Scenario.from_toml(path.read_text())
    by_name = st.scenario(SCENARIO)
    assert by_path == by_str_path == by_name
    # the text names nothing, so its name stays the default
    assert by_text["tracking"] == by_path["tracking"]
    by_dict = st.Scenario(by_path.to_dict())
    assert by_dict == by_path
    assert st.Scenario.from_toml(by_path.to_toml()) == by_path
    assert SCENARIO in st.library_names()
    assert (by_path.agents, by_path.targets, by_path.steps) == (10, 100, by_path["steps"])


def test_fields_are_read_and_changed_one_by_one_and_validated() -> None:
    s = st.scenario(SCENARIO)
    assert s["tracking.horizon"] == s.get("tracking.horizon")
    s["tracking.horizon"] = 5
    assert s["tracking.horizon"] == 5
    s["seed"] = 11
    assert s.seed == 11
    s["tracking.rho"] = np.float64(0.5)
    assert s["tracking.rho"] == 0.5
    before = s.to_dict()
    with pytest.raises(st.ConfigError) as e:
        s["tracking.horizon"] = "five"
    assert e.value.field == "tracking.horizon"
    assert isinstance(e.value, ValueError)
    with pytest.raises(st.ConfigError) as e:
        s["tracking.horizon"] = 0
    assert e.value.field.startswith("tracking.horizon")
    with pytest.raises(st.ConfigError) as e:
        s["tracking.colour"] = 1
    assert e.value.field.startswith("tracking")
    with pytest.raises(st.ConfigError) as e:
        s["no_such_section"] = {"x": 1}
    assert "no_such_section" in str(e.value) or e.value.field == "scenario"
    with pytest.raises(st.ConfigError) as e:
        s.get("tracking.nothing")
    assert e.value.field == "tracking.nothing"
    # a refused change changes nothing
    assert s.to_dict() == before


def test_bad_scenarios_raise_with_the_field_named(tmp_path: pathlib.Path) -> None:
    cases = [
        (lambda: st.Scenario(tmp_path / "missing.toml"), "scenario"),
        (lambda: st.Scenario.from_toml("steps = -3"), "steps"),
        (lambda: st.Scenario.from_toml("[tracking]\nhorizon = 'x'"), "tracking.horizon"),
        (lambda: st.Scenario({"tracking": {"dt": float("nan")}}), "tracking.dt"),
        (lambda: st.Scenario({"agents": {"count": 0}}), "agents"),
        (lambda: st.Scenario({"steps": object()}), "steps"),
        (lambda: st.Scenario.builtin("no-such-scenario"), "scenario"),
        (lambda: st.Scenario(42), "scenario"),  # type: ignore[arg-type]
    ]
    for make, field in cases:
        with pytest.raises(st.ConfigError) as e:
            make()
        assert e.value.field.startswith(field), (field, e.value.field, str(e.value))


def test_records_carry_arrays_with_their_shapes_and_dtypes() -> None:
    s = st.scenario(SCENARIO)
    s["steps"] = 3
    sim = st.Simulation(s)
    r = sim.step()
    assert r["k"] == 0
    assert r["agents"].shape == (10, 3) and r["agents"].dtype == np.float64
    assert r["targets"].shape == (100, 2) and r["targets"].dtype == np.float64
    assert r["centroids"].shape == (10, 2)
    assert r["target_ids"].tolist() == list(range(100))
    assert r["assignment"].shape == (100,) and r["assignment"].dtype == np.int64
    assert ((r["assignment"] >= 0) & (r["assignment"] < 10)).all()
    assert len(r["regions"]) == 10
    assert all(ring.ndim == 2 and ring.shape[1] == 2 for region in r["regions"] for ring in region)
    for metric in ["cost", "cost_single_step", "energy", "covered_fraction", "coverage_violations", "messages"]:
        assert metric in r
    assert sim.positions.shape == (10, 3) and sim.target_positions.shape == (100, 2)
    summary, records = sim.run(records=True)
    assert [x["k"] for x in records] == [1, 2]
    assert sim.finished and sim.k == 3
    assert summary["steps"] == 2
    with pytest.raises(st.ConfigError) as e:
        sim.step()
    assert e.value.field == "steps"


def test_a_run_from_python_is_the_command_line_run(tmp_path: pathlib.Path) -> None:
    summary, trace = cli_run(SCENARIO, tmp_path)
    py_summary, py_records = st.Simulation(st.scenario(SCENARIO)).run(records=True)
    assert py_summary["mean_cost"] == summary["mean_cost"]
    assert py_summary["final_energy"] == summary["final_energy"]
    assert [r["cost"] for r in py_records] == [r["cost"] for r in trace]
    assert np.array_equal(py_records[-1]["agents"], np.array(trace[-1]["agents"]))


def test_solve_is_the_command_line_solve(tmp_path: pathlib.Path) -> None:
    request = {
        "model": "quadrotor",
        "horizon": 3,
        "dt": 1.0,
        "rho": 0.01,
        "phi": 0.01,
        "quadrotor": {"h_min": 10.0, "v_max": 2.0, "f_max": 2.0},
        "w_max": 3.0,
        "range": 50.0,
        "state": {"position": [50.0, 50.0, 15.0], "velocity": [0.5, -0.3, 0.0]},
        "targets": np.array([[40.1, 52.3], [61.0, 47.5]]),
        "formulation": "socp",
        "backend": "clarabel",
    }
    got = st.solve(request)
    as_text = dict(request, targets=request["targets"].tolist())  # type: ignore[attr-defined]
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(as_text))
    done = cli("solve", str(path))
    assert done.returncode == 0, done.stderr
    want = json.loads(done.stdout)
    for key in ["status", "objective", "inputs", "positions", "coverage_ok", "iterations"]:
        assert got[key] == want[key], key
    assert st.solve(json.dumps(as_text))["objective"] == want["objective"]
    for bad, field in [
        (dict(as_text, horizon=1), "horizon"),
        (dict(as_text, range=-2.0), "range"),
        (dict(as_text, colour=1), "colour"),
        (dict(as_text, state={"position": [50.0, 50.0]}), "state.position"),
    ]:
        with pytest.raises(st.ConfigError) as e:
            st.solve(bad)
        assert e.value.field.startswith(field), (field, e.value.field)
    with pytest.raises(st.ConfigError):
        st.solve("{not json")


def test_recorded_targets_carry_their_recorded_ids() -> None:
    s = st.Scenario(ROOT / "scenarios" / "recorded-skillcorner-quadrotor-gossip.toml")
    s["steps"] = 3
    r = st.Simulation(s).step()
    ids = r["target_ids"]
    assert len(ids) == len(r["targets"]) == r["targets_present"] == len(r["assignment"])
    assert all(isinstance(i, str) for i in ids)


def test_rust_work_releases_the_gil() -> None:
    # while one thread runs a simulation, another runs Python code (with
    # the GIL held throughout it could not: at most a tick or two)
    s = st.scenario("table-9-1-slow-quadrotor-gossip")
    s["steps"] = 200
    ticks: list[int] = []
    done = threading.Event()

    def count() -> None:
        while not done.is_set():
            ticks.append(1)
            done.wait(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        st.Simulation(s).run()
    finally:
        done.set()
        t.join()
    assert len(ticks) > 5
