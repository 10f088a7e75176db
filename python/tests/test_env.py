"""The environments: PettingZoo's and Gymnasium's own checks, the baseline
policy against `swarmtrack run`, shapes, dtypes and errors."""

from __future__ import annotations

import pathlib
import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

import swarmtrack as st
from conftest import cli_run
from swarmtrack.env import BaselinePolicy, TeamEnv, TrackingEnv


def test_pettingzoo_parallel_api_test_passes() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning of the test is a failure here
        parallel_api_test(TrackingEnv(horizon=25, max_targets=16, baseline=False), num_cycles=100)
    parallel_api_test(TrackingEnv("table-9-1-slow-fixedwing-gossip", horizon=10), num_cycles=100)


def test_gymnasium_check_env_passes() -> None:
    check_env(TeamEnv(horizon=25, max_targets=16, baseline=False), skip_render_check=True)
    check_env(TeamEnv("table-9-1-slow-fixedwing-gossip", horizon=10), skip_render_check=True)


@pytest.mark.parametrize(
    "scenario", ["table-9-1-slow-quadrotor-sync", "table-9-1-fast-quadrotor-gossip", "table-9-1-slow-fixedwing-gossip"]
)
def test_the_baseline_policy_reproduces_the_run(scenario: str, tmp_path: pathlib.Path) -> None:
    summary, trace = cli_run(scenario, tmp_path)
    env = TrackingEnv(scenario)
    policy = BaselinePolicy(env)
    obs, _ = env.reset()
    costs = []
    rewards = 0.0
    while env.agents:
        obs, reward, _, truncated, infos = env.step(policy(obs))
        costs.append(env.last_cost)
        rewards += sum(reward.values())
        penalties = sum(i["uncovered"] for i in infos.values()) * 1000.0
        shares = sum(i["share"] for i in infos.values())
        assert shares == pytest.approx(env.last_cost, rel=1e-12)
        assert -sum(reward.values()) == pytest.approx(shares + penalties, rel=1e-12)
    want = [r["cost_single_step"] for r in trace]
    assert len(costs) == len(want) == summary["steps"]
    assert costs == want  # step for step, to the last bit
    episode, run = sum(costs), sum(want)
    assert abs(episode - run) <= 1e-9 * abs(run)
    # the single-agent wrapper too
    team = TeamEnv(scenario)
    team_policy = BaselinePolicy(team)
    o, _ = team.reset()
    team_costs = []
    done = False
    while not done:
        o, _, _, done, info = team.step(team_policy(o))
        team_costs.append(info["cost"])
    assert team_costs == want


def test_observations_and_actions_have_their_shapes_dtypes_and_bounds() -> None:
    env = TrackingEnv(max_targets=8, horizon=3)
    obs, infos = env.reset(seed=3)
    assert env.possible_agents == [f"uav_{i}" for i in range(10)]
    assert set(obs) == set(infos) == set(env.agents)
    for a in env.agents:
        o = obs[a]
        assert env.observation_space(a).contains(o)
        assert o["state"].shape == (6,) and o["state"].dtype == np.float64
        assert o["targets"].shape == (8, 2) and o["mask"].shape == (8,) and o["mask"].dtype == np.int8
        assert o["active"].tolist() == [1]
        space = env.action_space(a)
        assert space.shape == (3,) and space.dtype == np.float64
        assert space.high[0] == env.scenario["quadrotor.f_max"]
    fw = TrackingEnv("table-9-1-slow-fixedwing-gossip", horizon=2)
    assert fw.action_space("uav_0").shape == (1,)
    assert fw.action_space("uav_0").high[0] == fw.scenario["fixed_wing.u_max"]
    team = TeamEnv(max_targets=8, horizon=3)
    o, _ = team.reset(seed=3)
    assert o["state"].shape == (10, 6) and o["targets"].shape == (10, 8, 2) and o["active"].shape == (10,)
    assert team.action_space.shape == (30,)
    # the same seed, the same episode
    a = team.action_space.sample()
    first = team.step(a)
    team.reset(seed=3)
    again = team.step(a)
    assert first[1] == again[1]
    assert np.array_equal(first[0]["state"], again[0]["state"])


def test_bad_actions_and_options_raise_with_the_field_named() -> None:
    env = TrackingEnv(horizon=2, max_targets=4)
    env.reset()
    core = env.core
    for actions, field in [(np.zeros(29), "actions"), (np.full(30, np.nan), "actions")]:
        with pytest.raises(st.ConfigError) as e:
            core.step(actions)
        assert e.value.field == field
    with pytest.raises(ValueError):
        env.step({"uav_0": np.zeros(4)})  # the wrong number of inputs for a quadrotor
    with pytest.raises(st.ConfigError) as e:
        env.step({"uav_0": np.array([np.inf, 0.0, 0.0])})
    assert e.value.field == "actions"
    env.step({})
    env.step({})
    assert env.agents == []
    with pytest.raises(st.ConfigError) as e:
        core.step(np.zeros(30))
    assert e.value.field == "step"
    for kwargs, field in [
        ({"horizon": 0}, "horizon"),
        ({"max_targets": 0}, "max_targets"),
        ({"uncovered_penalty": -1.0}, "uncovered_penalty"),
        ({"scenario": {"agents": {"count": 0}}}, "agents"),
        ({"scenario": "no-such-scenario"}, "scenario"),
    ]:
        with pytest.raises(st.ConfigError) as e:
            TrackingEnv(**kwargs)  # type: ignore[arg-type]
        assert e.value.field.startswith(field), (field, e.value.field)
    quiet = TrackingEnv(baseline=False, horizon=2)
    with pytest.raises(st.ConfigError) as e:
        quiet.baseline_actions()
    assert e.value.field == "baseline"
