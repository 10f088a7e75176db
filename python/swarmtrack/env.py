"""The closed loop as multi-agent environments (PettingZoo and Gymnasium).

Each UAV is an agent. Per agent ``uav_i``:

- **action**: its control input within its vehicle's limits, a float64
  ``Box``: 3 numbers in ``[-f_max, f_max]`` for a quadrotor (its
  acceleration), 1 in ``[-u_max, u_max]`` for a fixed-wing (its turn rate);
  larger values are clipped as the actuators clip them;
- **observation**: a ``Dict`` of ``state`` (6: position ``E, N, h`` and
  velocity), ``centroid`` (2: its region's centroid after this step's
  assignment), ``targets`` (``max_targets`` x 2: the positions it
  measures, nearest first when it senses more), ``mask`` (``max_targets``,
  int8: 1 where a row of ``targets`` is filled) and ``active`` (1, int8: 0
  once it has left the team);
- **reward**: minus its share of J (2.7): the squared distances to the
  targets whose closest agent it is plus ``rho * ||u||^2``, minus
  ``uncovered_penalty`` per target out of everyone's sensing range whose
  closest agent it is. Without penalties the rewards sum to ``-J``.

An episode lasts ``horizon`` steps (the scenario's ``steps`` by default)
and ends by truncation. The world is the one ``swarmtrack run`` simulates:
with :class:`BaselinePolicy` (the thesis's two-layer controller, its first
planned inputs) an episode reproduces the run of the same scenario and
seed step for step; ``infos[agent]["cost"]`` is J of the step.
"""

from __future__ import annotations

import os
from typing import Any, Dict, Optional, Union

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ._swarmtrack import EnvCore, Scenario

__all__ = ["BaselinePolicy", "TeamEnv", "TrackingEnv", "parallel_env"]

ScenarioLike = Union[Scenario, str, "os.PathLike[str]", Dict[str, Any]]

#: The scenario an environment runs when none is given: Table 9.1, slow
#: targets, quadrotors, gossip (10 agents, 100 targets).
DEFAULT_SCENARIO = "table-9-1-slow-quadrotor-gossip"


def _as_scenario(scenario: ScenarioLike) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, str) and "\n" not in scenario and "=" not in scenario and not scenario.endswith(".toml"):
        return Scenario.builtin(scenario)
    return Scenario(scenario)


class _Core:
    """What both environments share: the Rust core and its shapes."""

    def __init__(
        self,
        scenario: ScenarioLike,
        seed: Optional[int],
        horizon: Optional[int],
        max_targets: Optional[int],
        uncovered_penalty: float,
        baseline: bool,
    ) -> None:
        self.scenario = _as_scenario(scenario)
        self.core = EnvCore(
            self.scenario,
            seed=seed,
            horizon=horizon,
            max_targets=max_targets,
            uncovered_penalty=uncovered_penalty,
            baseline=baseline,
        )
        self.n = self.core.agents
        self.k = self.core.max_targets
        self.dims = list(self.core.action_dims)
        self.bounds = list(self.core.action_bounds)
        self.offsets = [0]
        for d in self.dims:
            self.offsets.append(self.offsets[-1] + d)
        self.total = self.offsets[-1]


class TrackingEnv(ParallelEnv):  # type: ignore[misc]
    """The PettingZoo ``ParallelEnv``: one agent per UAV (module docs).

    ``scenario`` is a :class:`swarmtrack.Scenario`, a built-in scenario's
    name, a TOML path or text, or a dict; ``seed`` replaces its seed,
    ``horizon`` its number of steps. ``baseline=False`` skips the thesis's
    tracking problems each step (then :meth:`baseline_actions` is not
    available), for a policy that never reads them.
    """

    metadata = {"name": "swarmtrack_tracking_v0", "render_modes": []}

    def __init__(
        self,
        scenario: ScenarioLike = DEFAULT_SCENARIO,
        seed: Optional[int] = None,
        horizon: Optional[int] = None,
        max_targets: Optional[int] = None,
        uncovered_penalty: float = 1000.0,
        baseline: bool = True,
    ) -> None:
        self._c = _Core(scenario, seed, horizon, max_targets, uncovered_penalty, baseline)
        self.possible_agents = [f"uav_{i}" for i in range(self._c.n)]
        self.agents = list(self.possible_agents)
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.render_mode = None
        k = self._c.k
        self._observation_spaces = {
            a: spaces.Dict(
                {
                    "state": spaces.Box(-np.inf, np.inf, (6,), np.float64),
                    "centroid": spaces.Box(-np.inf, np.inf, (2,), np.float64),
                    "targets": spaces.Box(-np.inf, np.inf, (k, 2), np.float64),
                    "mask": spaces.Box(0, 1, (k,), np.int8),
                    "active": spaces.Box(0, 1, (1,), np.int8),
                }
            )
            for a in self.possible_agents
        }
        self._action_spaces = {
            a: spaces.Box(-self._c.bounds[i], self._c.bounds[i], (self._c.dims[i],), np.float64)
            for i, a in enumerate(self.possible_agents)
        }
        self._last_cost = float("nan")

    # one space object per agent, as PettingZoo asks: made once, returned
    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self._action_spaces[agent]

    @property
    def core(self) -> EnvCore:
        """The Rust core (flat arrays)."""
        return self._c.core

    @property
    def scenario(self) -> Scenario:
        """The scenario of the episodes."""
        return self._c.scenario

    @property
    def last_cost(self) -> float:
        """J (2.7) of the last step (the record's ``cost_single_step``)."""
        return self._last_cost

    def _observations(self) -> dict[str, dict[str, npt.NDArray[Any]]]:
        state, centroid, targets, mask, active = self._c.core.observe()
        return {
            a: {
                "state": state[i],
                "centroid": centroid[i],
                "targets": targets[i],
                "mask": mask[i],
                "active": active[i : i + 1],
            }
            for a, i in ((a, self._index[a]) for a in self.agents)
        }

    def reset(
        self, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, dict[str, npt.NDArray[Any]]], dict[str, dict[str, Any]]]:
        """A new episode, on ``seed`` when given (else the scenario's)."""
        self._c.core.reset(seed)
        self.agents = list(self.possible_agents)
        return self._observations(), {a: {} for a in self.agents}

    def flat_actions(self, actions: dict[str, Any]) -> npt.NDArray[np.float64]:
        """Every agent's input in one array (a missing agent's is zeros)."""
        flat = np.zeros(self._c.total, dtype=np.float64)
        for a, u in actions.items():
            i = self._index[a]
            flat[self._c.offsets[i] : self._c.offsets[i + 1]] = u
        return flat

    def step(self, actions: dict[str, Any]) -> tuple[
        dict[str, dict[str, npt.NDArray[Any]]],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        rewards, shares, uncovered, cost, done = self._c.core.step(self.flat_actions(actions))
        self._last_cost = cost
        agents = self.agents
        observations = self._observations()
        reward = {a: float(rewards[self._index[a]]) for a in agents}
        terminations = dict.fromkeys(agents, False)
        truncations = dict.fromkeys(agents, done)
        infos = {
            a: {"share": float(shares[self._index[a]]), "uncovered": int(uncovered[self._index[a]]), "cost": cost}
            for a in agents
        }
        if done:
            self.agents = []
        return observations, reward, terminations, truncations, infos

    def baseline_actions(self) -> dict[str, npt.NDArray[np.float64]]:
        """The thesis's two-layer controller's inputs for this step."""
        flat = self._c.core.baseline_actions()
        o = self._c.offsets
        return {a: flat[o[i] : o[i + 1]] for a, i in ((a, self._index[a]) for a in self.agents)}

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None


def parallel_env(**kwargs: Any) -> TrackingEnv:
    """PettingZoo's constructor convention: ``TrackingEnv(**kwargs)``."""
    return TrackingEnv(**kwargs)


class TeamEnv(gymnasium.Env[dict[str, Any], Any]):
    """The whole team as one Gymnasium agent: the action is every UAV's
    input in agent order (one ``Box``), the observation the per-agent
    arrays stacked (``state`` (n, 6), ``centroid`` (n, 2), ``targets``
    (n, K, 2), ``mask`` (n, K), ``active`` (n,)), the reward the sum of the
    agents' rewards (``-J`` less the penalties). Arguments as
    :class:`TrackingEnv`.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        scenario: ScenarioLike = DEFAULT_SCENARIO,
        seed: Optional[int] = None,
        horizon: Optional[int] = None,
        max_targets: Optional[int] = None,
        uncovered_penalty: float = 1000.0,
        baseline: bool = True,
    ) -> None:
        self._c = _Core(scenario, seed, horizon, max_targets, uncovered_penalty, baseline)
        n, k = self._c.n, self._c.k
        bounds = np.concatenate([np.full(d, b) for d, b in zip(self._c.dims, self._c.bounds)])
        self.action_space = spaces.Box(-bounds, bounds, (self._c.total,), np.float64)
        self.observation_space = spaces.Dict(
            {
                "state": spaces.Box(-np.inf, np.inf, (n, 6), np.float64),
                "centroid": spaces.Box(-np.inf, np.inf, (n, 2), np.float64),
                "targets": spaces.Box(-np.inf, np.inf, (n, k, 2), np.float64),
                "mask": spaces.Box(0, 1, (n, k), np.int8),
                "active": spaces.Box(0, 1, (n,), np.int8),
            }
        )
        self.render_mode = None

    @property
    def core(self) -> EnvCore:
        """The Rust core (flat arrays)."""
        return self._c.core

    def _observation(self) -> dict[str, npt.NDArray[Any]]:
        state, centroid, targets, mask, active = self._c.core.observe()
        return {"state": state, "centroid": centroid, "targets": targets, "mask": mask, "active": active}

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, npt.NDArray[Any]], dict[str, Any]]:
        super().reset(seed=seed)
        self._c.core.reset(seed)
        return self._observation(), {}

    def step(
        self, action: npt.NDArray[np.float64]
    ) -> tuple[dict[str, npt.NDArray[Any]], float, bool, bool, dict[str, Any]]:
        rewards, shares, uncovered, cost, done = self._c.core.step(np.asarray(action, dtype=np.float64))
        info = {"cost": cost, "shares": shares, "uncovered": uncovered}
        return self._observation(), float(rewards.sum()), False, done, info

    def baseline_actions(self) -> npt.NDArray[np.float64]:
        """The thesis's two-layer controller's inputs for this step."""
        return self._c.core.baseline_actions()


class BaselinePolicy:
    """The thesis's two-layer controller as a policy of either environment:
    ``policy(observation)`` returns the first planned inputs of every
    agent's own tracking problem for the current step (the environment
    must be made with ``baseline=True``, the default).
    """

    def __init__(self, env: Union[TrackingEnv, TeamEnv]) -> None:
        self.env = env

    def __call__(self, observation: Any = None) -> Any:
        return self.env.baseline_actions()
