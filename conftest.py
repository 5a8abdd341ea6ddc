"""pytest hooks for every run of this repository's tests: the unit tests, the notebooks and the
solutions build (``make test``).

nbval starts a fresh Jupyter kernel for each notebook. With pytest-xdist, two workers may start
kernels at the same moment; a kernel whose randomly chosen ports were just taken by the other
one never answers, and nbval then fails every cell of that notebook with "Kernel didn't respond
in 60 seconds". That is a failure of the machine, not of the notebook: the kernel start is tried
once more, on new ports, before the notebook's cells are reported as errors.
"""
from __future__ import annotations

import logging
from typing import Any, Callable

KERNEL_START_TRIES = 2
"""How many times a notebook's kernel is started before its cells fail."""


def retrying(start: Callable[..., Any], tries: int = KERNEL_START_TRIES) -> Callable[..., Any]:
    """``start`` (nbval's ``start_new_kernel``) tried up to ``tries`` times while it raises
    RuntimeError (a kernel that did not answer in time); the last error is raised."""

    def start_kernel(*args: Any, **kwargs: Any) -> Any:
        for attempt in range(1, tries + 1):
            try:
                return start(*args, **kwargs)
            except RuntimeError:
                if attempt == tries:
                    raise
                logging.getLogger(__name__).warning("a notebook kernel did not start (try %d of %d); "
                                                    "starting another", attempt, tries)
        raise AssertionError("unreachable")  # pragma: no cover

    start_kernel.retried = True  # type: ignore[attr-defined]
    return start_kernel


def pytest_configure(config: Any) -> None:
    try:
        from nbval import kernel
    except ImportError:  # nbval is not installed: no notebooks to run
        return
    if not getattr(kernel.start_new_kernel, "retried", False):
        kernel.start_new_kernel = retrying(kernel.start_new_kernel)
