"""The ``learn`` and ``reproduce`` commands: one trial, or Table 5's protocol with its figures.

- ``python -m keepaway_lite learn --task 3v2 --hours 30 --seed 0 --out DIR [--reuse DIR ...] [--json]``:
  :func:`keepaway_lite.lab.training.learn`, its curve and policies written into ``DIR``;
- ``python -m keepaway_lite reproduce --profile quick|paper|smoke [--arms all] [--out DIR] [--json]``:
  :func:`keepaway_lite.lab.experiments.reproduce` (trials, baselines, metrics), then the run's
  figures (:func:`keepaway_lite.viz.run_figures.write_run_figures`).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any
from typing import Mapping as TMapping

from keepaway_lite._validate import check_int, check_range
from keepaway_lite.lab.curves import MetricWindows, transfer_metrics
from keepaway_lite.lab.experiments import (
    default_out_dir,
    jsonable,
    prepare_learn_out,
    replace_learn_out,
    reproduce,
    reuse_plan,
    reuse_text,
)
from keepaway_lite.lab.metrics import metrics_table
from keepaway_lite.lab.protocol import (
    ALL_ARMS,
    PROFILES,
    LearnParams,
    TransferParams,
    canonical_task,
    parse_arms,
)
from keepaway_lite.lab.provenance import environment
from keepaway_lite.lab.safe_io import check_out_dir
from keepaway_lite.lab.training import learn, save_outcome
from keepaway_lite.viz.run_figures import write_run_figures


def _print_result(result: TMapping[str, Any], as_json: bool, text: str) -> None:
    if as_json:
        print(json.dumps(jsonable(result), allow_nan=False))
    else:
        print(text)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from keepaway_lite._config import dataclass_from_args

    params = dataclass_from_args(LearnParams, args, field_size=args.field)
    transfer = dataclass_from_args(TransferParams, args, prefix="transfer_")
    out = Path(args.out) if args.out is not None else default_out_dir(args.profile)
    metrics = reproduce(
        profile=args.profile, seeds=args.seeds, workers=args.workers, out_dir=out,
        scheduler=args.scheduler, params=params, baseline_episodes=args.baseline_episodes,
        progress=not args.no_progress, keep_policies=args.keep_policies,
        replace_mismatched=args.replace_mismatched, arms=parse_arms(args.arms), transfer=transfer,
    )
    write_run_figures(out, metrics)
    _print_result(metrics, args.json, metrics_table(metrics) + f"\n\nfigures and metrics in {out}/")
    return 0


def _add_reproduce(sub: Any) -> None:
    from keepaway_lite._config import add_dataclass_arguments

    p = sub.add_parser("reproduce", help="the paper's Table 5 protocol: curves, Figures 1-3, metrics")
    p.add_argument("--profile", default="quick", choices=tuple(PROFILES), help="how much to run (default: quick)")
    p.add_argument("--seeds", type=int, default=None, help="seeds per arm (default: the profile's)")
    p.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 1)), help="local worker processes")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address: run the trials on that cluster")
    p.add_argument("--out", default=None,
                   help="output directory (default: results/<profile>); finished trials with the same spec "
                        "are kept and skipped")
    p.add_argument("--replace-mismatched", action="store_true",
                   help="run afresh the finished trials in --out whose spec differs (default: stop and list them)")
    p.add_argument("--baseline-episodes", type=int, default=300, help="episodes per baseline policy and task")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.add_argument("--keep-policies", default="all", choices=("all", "reused"),
                   help="'reused': at the end delete the policies no later trial reuses (as in data/)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--field", type=float, default=25.0, help="side of the square play region, m")
    p.add_argument("--arms", default="paper",
                   help=f"which arms: 'paper' (scratch and reuse, Table 5; the default), 'all', or a comma list "
                        f"of {', '.join(ALL_ARMS)} (scratch always runs: every arm is paired against it)")
    add_dataclass_arguments(p, LearnParams, skip=("field_size",))
    add_dataclass_arguments(p, TransferParams, prefix="transfer_")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_learn(args: argparse.Namespace) -> int:
    from keepaway_lite._config import dataclass_from_args

    params = dataclass_from_args(LearnParams, args, field_size=args.field)
    task = canonical_task(args.task)  # before it seeds anything: "3vs2" and "03v2" are "3v2"
    check_range("hours", args.hours, 0.0, None, low_open=True, finite=True)
    seed = check_int("seed", args.seed, 0)
    out = Path(args.out)
    prepare_learn_out(out, args.overwrite)
    reused = reuse_plan(task, args.reuse)  # a missing or empty --reuse folder stops here
    check_out_dir(out, "out")  # made now, and proved writable before the hours of learning
    t0 = time.perf_counter()
    outcome = learn(task, args.hours, seed, params, library_sources=args.reuse)
    staging = Path(tempfile.mkdtemp(prefix=".tmp-learn-", dir=out))  # the same file system as out
    try:
        save_outcome(outcome, staging, task, seed)
        replace_learn_out(out, staging)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    c = outcome.curve
    windows = MetricWindows(jump_hours=min(1.0, c.hours), final_hours=min(5.0, c.hours),
                            bin_hours=min(1.0, c.hours))
    result = {
        "task": task, "field": args.field, "seed": seed, "hours": c.hours, "episodes": len(c),
        "cycles": outcome.cycles, "turnover_fraction": outcome.turnovers / max(1, len(c)),
        "reuse": [str(r) for r in args.reuse], "reused": reused, "params": asdict(params),
        "metrics": transfer_metrics(c, windows), "wall_seconds": time.perf_counter() - t0,
        "cycles_per_second": outcome.cycles / max(1e-9, time.perf_counter() - t0),
        "out": str(out), "provenance": environment(),
    }
    m = result["metrics"]
    _print_result(result, args.json,
                  f"{task}: {len(c)} episodes, {c.hours:.2f} simulated h; first hour {m['jump_start_s']:.2f} s, "
                  f"last hours {m['asymptote_s']:.2f} s; curve and policies in {out}/\n{reuse_text(reused)}")
    return 0


def _add_learn(sub: Any) -> None:
    from keepaway_lite._config import add_dataclass_arguments

    p = sub.add_parser("learn", help="train keepers on one task (from scratch, or reusing policies)")
    p.add_argument("--task", default="3v2", help="NvM: keepers v takers (3v2, 4v3, 5v4)")
    p.add_argument("--field", type=float, default=25.0, help="side of the square play region, m")
    p.add_argument("--hours", type=float, default=30.0, help="simulated training hours")
    p.add_argument("--seed", type=int, default=0, help="seed of every random draw")
    p.add_argument("--out", required=True, help="directory for curve.csv and keeper<i>.npz/.json")
    p.add_argument("--reuse", nargs="*", default=[], metavar="DIR",
                   help="directories of earlier policies (keeper<i>.npz / .json): keeper i reuses its own, mapped "
                        "by rho; a missing folder or one without policies is an error, keepers the earlier task "
                        "did not have learn without it")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an earlier learn run in --out (its files are cleared; other files are refused)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    add_dataclass_arguments(p, LearnParams, skip=("field_size",))
    p.set_defaults(func=_cmd_learn)


def register(sub: Any) -> None:
    """Add the ``learn`` and ``reproduce`` commands."""
    _add_learn(sub)
    _add_reproduce(sub)
