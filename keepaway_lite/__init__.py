"""keepaway_lite: a notebook-first teaching kit for Policy Reuse in reinforcement learning.

The package implements the system of Fernandez, Garcia and Veloso,
"Probabilistic Policy Reuse for Inter-Task Transfer Learning": extended MDPs
(domains and tasks), the pi-reuse exploration strategy, PRQ-Learning with its
reuse gains and a policy library, Policy Reuse across domains through a
state/action mapping rho, and a pure-Python Keepaway (3v2, 4v3, 5v4) on pymunk
as the testbed. Modules, one idea each: see ARCHITECTURE.md.

When Gymnasium is installed (the ``envs`` extra), importing the package also imports
:mod:`keepaway_lite.envs`, which registers the ids ``keepaway_lite/Keepaway3v2-v0``,
``-4v3-v0`` and ``-5v4-v0`` for ``gymnasium.make``; without it the core imports as before.
"""
from __future__ import annotations

from importlib.util import find_spec

__version__ = "0.4.0"

if find_spec("gymnasium") is not None:  # the optional [envs] extra: register the Gymnasium ids
    from keepaway_lite import envs  # noqa: F401  (gymnasium.make works after ``import keepaway_lite``)
