"""The kit's main job (``make run``): the paper's reproduction at the quick profile."""
from __future__ import annotations

import argparse
import os
from typing import Any


def _cmd_main(args: argparse.Namespace) -> int:
    from keepaway_lite.experiments import metrics_table, reproduce

    metrics = reproduce(profile=args.profile, seeds=args.seeds, workers=args.workers, out_dir=args.out)
    print(metrics_table(metrics))
    print(f"\nFigures 1-3 and metrics.json are in {args.out}/")
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("main", help="the main job: reproduce the paper's experiments (quick profile)")
    p.add_argument("--out", default="results", help="output directory")
    p.add_argument("--profile", default="quick", help="quick (minutes) or paper (about an hour)")
    p.add_argument("--seeds", type=int, default=None, help="seeds per arm (default: the profile's)")
    p.add_argument("--workers", type=int, default=max(1, os.cpu_count() or 1), help="worker processes")
    p.set_defaults(func=_cmd_main)
