"""The speed benchmark: learning cycles/s of both engines beside a plain pymunk loop.

Not a timed test: ``python -m keepaway_lite bench --suite`` prints, measured in one run,

- the **plain pymunk loop**: 10 circle bodies in a Space, each cycle every body's
  velocity set from Python (``body.velocity = ...``), then ``Space.step`` — what any
  pymunk simulation driven from Python costs, the yardstick;
- for each task, the **learning** speed (simulated cycles per wall second) of a team of
  Sarsa(lambda) keepers exploring as in the paper (what a reproduction runs), with the
  compiled engine (``numba``) and with the same kernels run as Python (``python``);
- their ratios to the plain loop, and the compiled engine's speed-up over the Python one.

Ratios measured in one run travel between machines better than absolute times (these
machines are shared and noisy). The first call of the compiled kernels in a process
loads them from Numba's cache (or compiles them, the first time: ``--cold`` times that
with an empty cache).
"""
from __future__ import annotations

import gc
import os
import tempfile
import time
from typing import Any

import numpy as np

from keepaway_lite._validate import check_int

#: The speed targets of issue 15 on a 2-core machine: learning cycles/s over the plain loop's.
TARGET_RATIOS: dict[str, float] = {"3v2": 1.2, "4v3": 1.0, "5v4": 0.8}


def plain_pymunk_loop(steps: int = 20000, bodies: int = 10, seed: int = 0) -> float:
    """Steps per second of the yardstick loop: ``bodies`` circles (radius 0.3 m, random places
    on a 25 m field), each step every body's velocity set from Python, then ``Space.step(1)``."""
    import pymunk

    check_int("steps", steps, 1)
    check_int("bodies", bodies, 1)
    rng = np.random.default_rng(seed)
    space = pymunk.Space()
    body_list = []
    for _ in range(bodies):
        b = pymunk.Body(1.0, float("inf"))
        b.position = tuple(rng.uniform(-12.5, 12.5, 2))
        space.add(b, pymunk.Circle(b, 0.3))
        body_list.append(b)
    v = rng.uniform(-0.05, 0.05, (steps % 97 + 97, bodies, 2)).tolist()
    gc.collect()  # as before the learning runs (learning_speed)
    t0 = time.perf_counter()
    for k in range(steps):
        row = v[k % len(v)]
        for i, b in enumerate(body_list):
            b.velocity = row[i]
        space.step(1.0)
    return steps / (time.perf_counter() - t0)


def learning_speed(task: str = "3v2", engine: str = "numba", cycles: int = 20000, seed: int = 0,
                   field: float = 25.0) -> dict[str, Any]:
    """Cycles per second of a learning team (paper exploration) over at least ``cycles``
    cycles in whole episodes, played as a learning trial plays them (each episode reset from
    its :func:`~keepaway_lite.lab.training.episode_seed`, :data:`~keepaway_lite.lab.training.RUN_EPISODES`
    at a time through ``env.run_episodes``), after one warm-up episode (which loads the kernels)."""
    from keepaway_lite.keepaway.config import KeepawayConfig
    from keepaway_lite.keepaway.env import KeepawayEnv
    from keepaway_lite.lab.protocol import LearnParams
    from keepaway_lite.lab.training import RUN_EPISODES, episode_seed, episode_seeds, make_keepers

    check_int("cycles", cycles, 1)
    cfg = KeepawayConfig.for_task(task, field, engine=engine)
    t0 = time.perf_counter()
    env = KeepawayEnv(cfg, seed=seed)
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed + 1).spawn(cfg.n_keepers)]
    team = make_keepers(env, LearnParams(field_size=cfg.field_length), [], rngs)
    env.run_episodes(team, [episode_seed(cfg.task, seed, 0)])
    warm = time.perf_counter() - t0
    n = episodes = 0
    # What importing and compiling left is collected first: else a full collection of it (0.1 s after
    # loading the kernels, 0.2 s after compiling them) falls inside some of the short timings.
    gc.collect()
    t0 = time.perf_counter()
    while n < cycles:  # the episodes' seeds are drawn inside the timing, as a trial draws them
        first = 1 + episodes  # episode 0 was the warm-up
        logs = env.run_episodes(team, episode_seeds(cfg.task, seed, first, RUN_EPISODES),
                                elapsed=n * cfg.cycle_seconds, stop_at=cycles * cfg.cycle_seconds)
        n += sum(log.cycles for log in logs)
        episodes += len(logs)
    wall = time.perf_counter() - t0
    return {"task": cfg.task, "engine": engine, "cycles": n, "episodes": episodes, "wall_s": wall,
            "cycles_per_second": n / wall, "first_episode_s": warm,
            "compiled_team": env.compiled_team(team) is not None}


def suite(cycles: int = 20000, python_cycles: int = 2000, tasks: tuple[str, ...] = ("3v2", "4v3", "5v4"),
          seed: int = 0, cold: bool = False) -> dict[str, Any]:
    """Each task's learning speed in both engines and the plain loop, in one run; with ``cold``
    the compiled kernels start from an empty cache (the compile time is the first episode's).

    The yardstick is noisy on a shared machine (one 20,000-step run of it read 70,000 to 98,000
    steps/s on the same idle machine), so it runs beside each task's compiled run and once more
    at the end, and the ratios are over the median of those runs (their spread is reported)."""
    if cold:
        os.environ["KEEPAWAY_NUMBA_CACHE"] = tempfile.mkdtemp(prefix="keepaway-numba-")
    from keepaway_lite import _jit

    rows = []
    plains = []
    ahead: dict[str, Any] = {}
    for task in tasks:
        nb = learning_speed(task, "numba", cycles, seed)
        if cold and not ahead:
            ahead = dict(_jit.last_ahead)  # the first compile: in two processes?
        plains.append(plain_pymunk_loop(cycles))  # right after the compiled run, on a warm machine
        py = learning_speed(task, "python", python_cycles, seed)
        rows.append({"task": task, "numba": nb, "python": py})
    plains.append(plain_pymunk_loop(cycles))
    plain = float(np.median(plains))
    for r in rows:
        r["ratio_numba_to_plain"] = r["numba"]["cycles_per_second"] / plain
        r["ratio_python_to_plain"] = r["python"]["cycles_per_second"] / plain
        r["speedup"] = r["numba"]["cycles_per_second"] / r["python"]["cycles_per_second"]
        r["target_ratio"] = TARGET_RATIOS.get(r["task"])
    return {"plain_pymunk_steps_per_second": plain, "plain_runs": plains, "rows": rows, "cold_cache": cold,
            "compiled_ahead": ahead}


def suite_table(result: dict[str, Any]) -> str:
    """The suite as a Markdown table."""
    plain = result["plain_pymunk_steps_per_second"]
    runs = result.get("plain_runs") or [plain]
    lines = [f"plain pymunk loop (10 bodies, velocities set from Python, Space.step): {plain:,.0f} steps/s, the "
             f"median of {len(runs)} runs in this one ({min(runs):,.0f} to {max(runs):,.0f})", "",
             "| task | numba cycles/s | python cycles/s | numba / plain | target | numba / python |"
             " first episode, numba (s) |",
             "| --- | ---: | ---: | ---: | ---: | ---: | ---: |"]
    for r in result["rows"]:
        nb, py = r["numba"], r["python"]
        target = "" if r["target_ratio"] is None else f"{r['target_ratio']:.1f}"
        lines.append(f"| {r['task']} | {nb['cycles_per_second']:,.0f} | {py['cycles_per_second']:,.0f} | "
                     f"{r['ratio_numba_to_plain']:.2f} | {target} | {r['speedup']:.1f} | "
                     f"{nb['first_episode_s']:.1f} |")
    ahead = result.get("compiled_ahead")
    if ahead:
        team = ", ".join(n.rsplit(".", 1)[1] for n in ahead["there"])
        lines += ["", (f"the first compile in two processes: {ahead['here_s']:.1f} s of the cycle's kernels here while "
                       f"a helper compiled the team's ({team}), then {ahead['wait_s']:.1f} s waiting for it (its exit "
                       f"code {ahead['helper']})")]
    return "\n".join(lines)
