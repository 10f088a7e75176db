"""swarmtrack: collaborative multi-UAV multi-target tracking from Python.

The two-layer method of the thesis (Voronoi/Lloyd assignment, then each
agent's receding-horizon convex tracking problem) in Rust, reached in NumPy
terms:

- :class:`Scenario`: a scenario from a TOML path, a TOML text or a dict,
  read and changed field by field (``s["tracking.horizon"] = 5``);
- :class:`Simulation`: steps and runs it; each step's record is a dict
  with NumPy arrays (``agents`` (n, 3), ``targets`` (m, 2), ``assignment``,
  ``centroids``, ``regions``) beside every metric of the trace;
- :func:`solve`: one tracking problem, as ``swarmtrack solve`` takes it;
- :mod:`swarmtrack.env`: a PettingZoo ``ParallelEnv`` (one agent per UAV),
  a single-agent Gymnasium wrapper, and the thesis's controller as a
  baseline policy in both.

Bad input raises :class:`ConfigError` (a ``ValueError``) whose ``field``
names the offending field. Rust work runs with the GIL released.
"""

from ._swarmtrack import (
    ConfigError,
    EnvCore,
    Scenario,
    Simulation,
    __version__,
    library_names,
    solve,
)

__all__ = [
    "ConfigError",
    "EnvCore",
    "Scenario",
    "Simulation",
    "__version__",
    "library_names",
    "scenario",
    "solve",
]


def scenario(name: str) -> Scenario:
    """A built-in scenario by its file stem (see :func:`library_names`)."""
    return Scenario.builtin(name)
