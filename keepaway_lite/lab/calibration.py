"""Benchmark policies on the Keepaway tasks: mean episode durations with 95% CIs.

``play_episodes`` plays a team on an env; ``run_baseline`` plays one policy on one task; ``calibrate`` runs every policy
(random, hold, Pass K2, hand-coded) on 3v2, 4v3 and 5v4 on 25 x 25 and 3v2 on
20 x 20, writes ``data/calibration.json`` and returns the rows; ``markdown_table``
formats them. The published figures the simulator is compared with are in
``PUBLISHED`` (seconds).
"""
from __future__ import annotations

import json
import math
import os
import platform
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from keepaway_lite._validate import check_int
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.keepaway.policies import (
    POLICY_NAMES,
    canonical_policy_name,
    make_team,
)
from keepaway_lite.lab.stats import mean_ci

#: Published mean episode durations (s): the paper (Fernandez, Garcia, Veloso) on 25 x 25.
PUBLISHED: dict[tuple[str, str, str], float] = {
    ("3v2", "25x25", "random"): 7.25,
    ("3v2", "25x25", "pass-k2"): 8.17,
    ("4v3", "25x25", "random"): 5.56,
    ("4v3", "25x25", "pass-k2"): 5.83,
}

#: The calibration grid: (task, field side in m).
CALIBRATION_TASKS: tuple[tuple[str, float], ...] = (("3v2", 25.0), ("4v3", 25.0), ("5v4", 25.0), ("3v2", 20.0))


@dataclass(frozen=True)
class BaselineResult:
    """Episode-duration statistics of one policy on one task."""

    task: str
    """``"NvM"``."""
    field: str
    """``"LxW"`` in metres."""
    policy: str
    """Canonical policy name."""
    episodes: int
    """Episodes played."""
    mean_s: float
    """Mean episode duration, s."""
    ci95_s: float
    """Half-width of the 95% confidence interval of the mean (Student t), s."""
    std_s: float
    """Standard deviation of the durations (ddof = 1), s."""
    turnover_fraction: float
    """Share of episodes ended by a turnover (the rest: ball out of the region)."""
    cycles: int
    """Cycles simulated."""
    seed: int
    """Seed of the environment (the random policy draws from a child seed)."""
    wall_s: float
    """Wall-clock time of the run, s."""

    @property
    def cycles_per_second(self) -> float:
        """Simulation speed of the run, cycles per wall-clock second."""
        return self.cycles / self.wall_s if self.wall_s > 0 else math.inf


def mean_ci95(values: Sequence[float]) -> tuple[float, float, float]:
    """(mean, 95% CI half-width, std with ddof = 1) of ``values`` (:func:`keepaway_lite.lab.stats.mean_ci`)."""
    if len(values) == 0:
        raise ValueError("values must not be empty, got 0 values")
    ci = mean_ci(values)
    return ci.mean, ci.half_width, ci.std


def play_episodes(env: KeepawayEnv, team: Sequence[object], episodes: int) -> list:
    """Play ``episodes`` episodes of ``team`` (one Agent per keeper) on ``env``; their EpisodeLogs."""
    check_int("episodes", episodes, 1)
    return [env.run_episode(team) for _ in range(episodes)]


def run_baseline(task: str = "3v2", field: float = 25.0, policy: str = "random",
                 episodes: int = 1000, seed: int = 0,
                 config: KeepawayConfig | None = None) -> BaselineResult:
    """Play ``episodes`` episodes of ``policy`` on ``task`` (all keepers use the policy)."""
    check_int("episodes", episodes, 1)
    name = canonical_policy_name(policy)
    cfg = config if config is not None else KeepawayConfig.for_task(task, field)
    env_seed, policy_seed = np.random.SeedSequence(seed).spawn(2)
    env = KeepawayEnv(cfg, seed=int(env_seed.generate_state(1)[0]))
    team = make_team(name, cfg, np.random.default_rng(policy_seed))
    t0 = time.perf_counter()
    logs = play_episodes(env, team, episodes)
    wall = time.perf_counter() - t0
    durations = np.array([log.seconds for log in logs])
    turnovers = sum(log.ended_by == "turnover" for log in logs)
    cycles = sum(log.cycles for log in logs)
    mean, ci, std = mean_ci95(durations)
    return BaselineResult(cfg.task, cfg.field_name, name, episodes, mean, ci, std,
                          turnovers / episodes, cycles, seed, wall)


def calibrate(episodes: int = 1000, seed: int = 0, out: str | Path | None = None,
              tasks: Iterable[tuple[str, float]] = CALIBRATION_TASKS,
              policies: Iterable[str] = POLICY_NAMES, progress: bool = False) -> list[BaselineResult]:
    """Run every policy on every task; write JSON to ``out`` when given."""
    rows = []
    for task, field in tasks:
        for pol in policies:
            r = run_baseline(task, field, pol, episodes, seed)
            rows.append(r)
            if progress:
                print(f"  {r.task} {r.field} {r.policy:10s} {r.mean_s:6.2f} +- {r.ci95_s:.2f} s "
                      f"({r.cycles_per_second:,.0f} cycles/s)", flush=True)
    if out is not None:
        write_json(rows, out, episodes=episodes, seed=seed)
    return rows


def write_json(rows: Sequence[BaselineResult], path: str | Path, **meta: object) -> None:
    """Write the rows with the published figures, the machine and the code that made them (the
    kit's version, code fingerprint and git commit: :func:`~keepaway_lite.lab.provenance.environment`)
    to a JSON file."""
    from keepaway_lite.lab.provenance import environment

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "description": "Mean Keepaway episode durations (s) of benchmark policies, keepaway_lite",
        "meta": {**meta, "python": platform.python_version(), "machine": platform.machine(),
                 "cpu": _cpu_model(), "cpu_count": os.cpu_count(), "provenance": environment()},
        "published": [{"task": t, "field": f, "policy": pol, "mean_s": v}
                      for (t, f, pol), v in PUBLISHED.items()],
        "results": [{**asdict(r), "cycles_per_second": r.cycles_per_second} for r in rows],
    }
    p.write_text(json.dumps(doc, indent=2) + "\n")


def _cpu_model() -> str:
    """The CPU model name (Linux /proc/cpuinfo), else platform.processor()."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def read_json(path: str | Path) -> list[BaselineResult]:
    """The rows of a calibration JSON file."""
    doc = json.loads(Path(path).read_text())
    keys = BaselineResult.__dataclass_fields__.keys()
    return [BaselineResult(**{k: r[k] for k in keys}) for r in doc["results"]]


def markdown_table(rows: Sequence[BaselineResult]) -> str:
    """A markdown table: task, field, policy, mean +- CI, std, turnover share, published."""
    lines = ["| task | field | policy | mean (s) | 95% CI | std (s) | turnover | episodes | published (s) |",
             "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in rows:
        pub = PUBLISHED.get((r.task, r.field, r.policy))
        lines.append(f"| {r.task} | {r.field} | {r.policy} | {r.mean_s:.2f} | +-{r.ci95_s:.2f} | "
                     f"{r.std_s:.2f} | {r.turnover_fraction:.2f} | {r.episodes} | "
                     f"{'' if pub is None else f'{pub:.2f}'} |")
    return "\n".join(lines)
