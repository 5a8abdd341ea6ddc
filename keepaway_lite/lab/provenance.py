"""Where a result comes from: a trial's identity (its full spec) and the record of
the code and machine that produced it.

- :func:`trial_identity`: everything that determines a trial's outcome (task, arm,
  seed, hours, every :class:`~keepaway_lite.lab.protocol.LearnParams` field including
  the field size, the greedy-checkpoint fields, the kit version, the fingerprint of
  the code that decides outcomes (:func:`code_fingerprint`, field ``code``), and the
  identities of the trials it reuses, recursively). Two trials with equal identities
  are the same experiment; the runner never reuses a finished trial whose recorded
  identity differs from the one asked for.
- :func:`code_fingerprint`: a sha256 of the package's source files that decide
  outcomes (every ``keepaway_lite/**/*.py`` for which :func:`decides_outcomes` is
  true: not the figures, the report, the course or the command line).
- :func:`spec_differences`: the fields in which two identities differ, as
  ``"path: old -> new"`` lines.
- :func:`environment`: the kit version, the code fingerprint, the git commit and
  whether the kit's code matches it (when the kit runs from a git checkout; None
  otherwise), the Python, numpy, pymunk (and numba, when it is installed) versions,
  the cores and the host name.

Everything here is JSON-ready (dicts, lists, strings, numbers, None).
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import platform
import socket
import subprocess
from pathlib import Path, PurePosixPath
from typing import Any, Iterable
from typing import Mapping as TMapping

#: The files and folders of a checkout whose state is the kit's code (``git_clean``).
CODE_PATHS: tuple[str, ...] = ("keepaway_lite", "pyproject.toml", "environment.txt")

_MISSING = "(missing)"

#: Modules (by name, wherever they live) that present results but never decide one: the command
#: line's entry points and the simulator's pictures (a frame drawn, an episode animated), beside the
#: folders below. See :func:`decides_outcomes`.
PRESENTATION_MODULES: frozenset[str] = frozenset({"cli", "__main__", "draw", "animate"})
#: Folders (any depth inside the package) whose modules present or teach and never decide an outcome.
PRESENTATION_FOLDERS: frozenset[str] = frozenset({"viz", "course"})

#: The field of :func:`trial_identity` (and of the baselines' cache) holding :func:`code_fingerprint`.
CODE_FIELD = "code"


def kit_version() -> str:
    """The kit's version (``keepaway_lite.__version__``)."""
    import keepaway_lite

    return str(keepaway_lite.__version__)


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        res = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout if res.returncode == 0 else None


def package_root() -> Path:
    """The folder of the ``keepaway_lite`` package this process imports (not of this module, which lives
    in its ``lab/`` wing)."""
    import keepaway_lite

    return Path(keepaway_lite.__file__).resolve().parent


@functools.lru_cache(maxsize=1)
def git_state() -> tuple[str | None, bool | None]:
    """``(commit, clean)`` of the git checkout the kit is imported from, else ``(None, None)``.

    ``clean`` is True when the kit's code (:data:`CODE_PATHS`) has no change against
    the commit, tracked or untracked; results, data and notebooks do not count.
    Read once per process.
    """
    package = package_root()
    top = _git(["rev-parse", "--show-toplevel"], package)
    if top is None:
        return None, None
    root = Path(top.strip())
    if not (root / "pyproject.toml").is_file() or package.parent != root:
        return None, None  # the kit is installed somewhere inside another repository
    commit = _git(["rev-parse", "HEAD"], root)
    status = _git(["status", "--porcelain", "--", *CODE_PATHS], root)
    if commit is None or status is None:
        return None, None
    return commit.strip(), status.strip() == ""


def decides_outcomes(relative: str | PurePosixPath) -> bool:
    """Whether the package's source file ``relative`` (a posix path inside ``keepaway_lite/``, such as
    ``"keepaway/physics.py"``) can change what a trial or a baseline measures, and so belongs in
    :func:`code_fingerprint`.

    The rule, by name so that it survives modules moving between sub-packages: every ``.py`` file
    decides outcomes except a module named in :data:`PRESENTATION_MODULES` (wherever it lives) and
    anything inside a folder named in :data:`PRESENTATION_FOLDERS` (``viz/`` and ``course/``,
    at any depth). A new module is part of the fingerprint until it is named here.
    """
    rel = PurePosixPath(relative)
    if rel.suffix != ".py" or any(part in PRESENTATION_FOLDERS for part in rel.parts[:-1]):
        return False
    return rel.stem not in PRESENTATION_MODULES


def fingerprint_files(root: str | Path) -> list[PurePosixPath]:
    """The files under the package folder ``root`` that :func:`code_fingerprint` hashes, sorted."""
    base = Path(root)
    found = (PurePosixPath(p.relative_to(base).as_posix()) for p in base.rglob("*.py") if p.is_file())
    return sorted(r for r in found if "__pycache__" not in r.parts and decides_outcomes(r))


def fingerprint_of(root: str | Path) -> str:
    """The sha256 (hex) over the sorted (relative path, bytes) of :func:`fingerprint_files` of ``root``."""
    base = Path(root)
    h = hashlib.sha256()
    for rel in fingerprint_files(base):
        data = (base / rel).read_bytes()
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """The fingerprint of the code that decides outcomes in this process: :func:`fingerprint_of` the
    package folder the kit is imported from (:func:`decides_outcomes` says which files count).

    Read once per process, so an edit during a run does not change it halfway. An edit of any
    counted file (the simulator, a learner, the protocol, the runner, ...) changes it, with or
    without a version bump or a commit; an edit of a figure or the report does not.
    """
    return fingerprint_of(package_root())


def environment() -> dict[str, Any]:
    """The code and machine this process runs on (kit, code fingerprint, git, Python, numpy, pymunk,
    numba if installed, cores, host)."""
    import numpy
    import pymunk

    commit, clean = git_state()
    out = {
        "kit_version": kit_version(),
        CODE_FIELD: code_fingerprint(),
        "git_commit": commit,
        "git_clean": clean,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "pymunk": pymunk.version,
        "cores": os.cpu_count(),
        "host": socket.gethostname(),
        "platform": platform.platform(),
    }
    try:
        import numba  # an optional engine: recorded when it is there
    except ImportError:
        pass
    else:
        out["numba"] = str(numba.__version__)
    return out


def trial_identity(spec: Any, reuses: TMapping[str, TMapping[str, Any]] | None = None) -> dict[str, Any]:
    """The full spec of one trial, as JSON-ready data.

    ``spec`` is a :class:`~keepaway_lite.lab.protocol.TrialSpec`; every field of it (and of
    its ``params``) is included, so a field added later is part of the identity too,
    except a top-level field of the spec whose value is None: an optional setting that
    only some arms use (None for the others) leaves those others' identity unchanged.
    ``code`` is :func:`code_fingerprint`: a trial made by other code is another trial.
    ``reuses`` maps each of the spec's dependencies to that trial's identity; it must
    name exactly ``spec.dependencies``.
    """
    reuses = dict(reuses or {})
    if sorted(reuses) != sorted(spec.dependencies):
        raise ValueError(
            f"reuses must name the dependencies of {spec.key}, {list(spec.dependencies)}, got {sorted(reuses)}"
        )
    fields = {k: v for k, v in dataclasses.asdict(spec).items() if v is not None}
    ident = {"trial": spec.key, **fields, "kit_version": kit_version(), CODE_FIELD: code_fingerprint(),
             "reuses": {k: reuses[k] for k in spec.dependencies}}
    return json.loads(json.dumps(ident))  # tuples as lists, as read back from done.json


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        if not d and prefix:
            out[prefix] = {}
        return out
    return {prefix: d}


def spec_differences(
    old: TMapping[str, Any] | None, new: TMapping[str, Any], ignore: Iterable[str] = (),
    implied: TMapping[str, Any] | None = None,
) -> list[str]:
    """The fields in which the identity ``old`` (recorded) differs from ``new`` (asked for).

    Each difference is ``"dotted.path: old -> new"`` (``(missing)`` for an absent field),
    nested identities of reused trials included; a different (or absent) code fingerprint
    reads ``"code: made by other code (code fingerprint OLD -> NEW)"``. ``ignore`` lists field names left out
    at any depth (e.g. ``("kit_version",)``). ``old`` None: the whole spec is missing.
    ``implied`` maps a ``params`` field added to the kit after some trials were stored to the
    value every trial made before it had: such a field absent from ``old`` is no difference when
    ``new`` asks for that value (:data:`keepaway_lite.lab.protocol.ADDED_PARAMS`).
    """
    if old is None:
        return ["no recorded spec (made before trials recorded their spec)"]
    skip = set(ignore)
    a, b = _flatten(dict(old)), _flatten(dict(new))
    lines = []
    for path in sorted(set(a) | set(b)):
        if skip.intersection(path.split(".")):
            continue
        va, vb = a.get(path, _MISSING), b.get(path, _MISSING)
        if va == vb:
            continue
        parts = path.split(".")
        if (va == _MISSING and implied and len(parts) >= 2 and parts[-2] == "params"
                and parts[-1] in implied and vb == implied[parts[-1]]):
            continue
        if path.split(".")[-1] == CODE_FIELD:
            lines.append(f"{path}: made by other code (code fingerprint {_short(va)} -> {_short(vb)})")
        else:
            lines.append(f"{path}: {_show(va)} -> {_show(vb)}")
    return lines


def _short(v: Any) -> str:
    return "none recorded" if v == _MISSING else str(v)[:12]


def _show(v: Any) -> str:
    return v if v == _MISSING else json.dumps(v)
