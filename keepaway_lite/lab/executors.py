"""Where trials run: in this process, on a local spawn process pool, or on a Dask cluster.

:class:`make_executor` gives a ``concurrent.futures`` executor for ``workers`` and
``scheduler`` (:func:`check_scheduler_address`; :class:`SchedulerUnreachableError` when no
scheduler answers in time). A pool worker ignores SIGINT (Ctrl-C reaches the whole process
group; the parent decides), ends on SIGTERM or when its parent goes away, and leaves no
temporary folder behind; :func:`stop_pool` ends the workers at once.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
import shutil
import signal
import socket
import tempfile
import threading
import time
import uuid
from typing import Any, Callable, Iterator

from keepaway_lite._validate import check_int, check_range


class SchedulerUnreachableError(ConnectionError, ValueError):
    """No Dask scheduler answered at the address (or it has no worker) within the time allowed."""



class _InlineExecutor(cf.Executor):
    """Runs each submitted call at once in this process (workers = 1: easy to debug and profile).

    An exception of the call is set on the future; KeyboardInterrupt and SystemExit go through
    at once, as in any code run in the main thread.
    """

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        fut: cf.Future = cf.Future()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:
            fut.set_exception(exc)
        else:
            fut.set_result(result)
        return fut


#: Seconds between a worker process's looks at whether its parent is still there.
PARENT_WATCH_SECONDS = 1.0

_WORKER_TEMP: set[str] = set()  # the temporary folders of the trials this process is running


@contextlib.contextmanager
def worker_temp_dir(prefix: str) -> Iterator[str]:
    """A temporary folder for one trial (``prefix`` and a random name, in the system's temporary
    folder), deleted when the block ends and also when the worker is stopped midway
    (:func:`_leave_worker`). Its name is registered before the folder is made, so a stop that comes
    as the trial starts cannot leave it behind (a registered name with no folder yet is skipped)."""
    while True:
        folder = os.path.join(tempfile.gettempdir(), f"{prefix}{uuid.uuid4().hex[:12]}")
        _WORKER_TEMP.add(folder)
        try:
            os.mkdir(folder, 0o700)
            break
        except FileExistsError:  # another folder has that name: take another
            _WORKER_TEMP.discard(folder)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
        _WORKER_TEMP.discard(folder)


def _leave_worker(code: int) -> None:
    """End a worker process now, deleting the temporary folders of its running trials first."""
    for folder in list(_WORKER_TEMP):
        shutil.rmtree(folder, ignore_errors=True)
    os._exit(code)


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_WATCH_SECONDS)
        if os.getppid() != parent:
            _leave_worker(1)


def _worker_init(parent: int) -> None:
    """A pool worker's (or the progress Manager's) start: ignore SIGINT (Ctrl-C reaches the whole process
    group; the parent decides and stops the workers), end at once on SIGTERM (the parent's
    :func:`stop_pool`) or when the parent process goes away, leaving no temporary folder behind."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: _leave_worker(128 + signal.SIGTERM))
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="keepaway-parent-watch").start()


def stop_pool(executor: cf.Executor, timeout: float = 10.0) -> None:
    """Stop a process pool now: cancel what has not started and end its worker processes."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    # The pool's queue feeder thread may be halfway through writing a large call (a reuse trial
    # carries its source policies) into a pipe whose reader is about to be killed: it would block
    # forever, and the pool's manager thread (joined at interpreter exit) with it. Do not wait for it.
    call_queue = getattr(executor, "_call_queue", None)
    if call_queue is not None:
        with contextlib.suppress(Exception):
            call_queue.cancel_join_thread()
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = time.monotonic() + timeout
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)


#: Schemes of a Dask scheduler address :class:`make_executor` accepts.
SCHEDULER_SCHEMES = ("tcp", "tls", "inproc", "ucx", "ws", "wss")


def check_scheduler_address(address: str) -> tuple[str, str, int | None]:
    """``(scheme, host, port)`` of a Dask scheduler address such as ``tcp://127.0.0.1:8786`` (scheme
    ``tcp`` when none is given); ValueError naming ``scheduler`` when it is not one."""
    text = str(address).strip()
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    example = "an address like tcp://127.0.0.1:8786"
    if scheme not in SCHEDULER_SCHEMES:
        raise ValueError(f"scheduler must be {example} (scheme one of {', '.join(SCHEDULER_SCHEMES)}), "
                         f"got {address!r}")
    if scheme == "inproc":
        return scheme, rest, None
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"scheduler must be {example} (host and port), got {address!r}")
    return scheme, host, int(port)


class make_executor:
    """Context manager giving the executor trials run on.

    ``scheduler`` (a Dask scheduler address such as ``tcp://127.0.0.1:8786``)
    selects a Dask distributed cluster through its concurrent.futures executor;
    otherwise ``workers`` local processes (spawned; 1: in this process). A
    scheduler that does not answer within ``connect_timeout`` seconds (the TCP
    connection and the scheduler's first message), or has no worker within
    ``worker_timeout`` seconds, raises :class:`SchedulerUnreachableError`; an
    address that is not one raises ValueError before anything connects.

    Leaving the block on Ctrl-C or SIGTERM (a KeyboardInterrupt) or SystemExit
    stops the pool's workers at once instead of waiting for their trials.
    """

    def __init__(self, workers: int = 1, scheduler: str | None = None, connect_timeout: float = 5.0,
                 worker_timeout: float = 60.0) -> None:
        self.workers = check_int("workers", workers, 1)
        self.scheduler = scheduler
        if scheduler:
            check_scheduler_address(scheduler)
        self.connect_timeout = check_range("connect_timeout", connect_timeout, 0.0, None, low_open=True)
        self.worker_timeout = check_range("worker_timeout", worker_timeout, 0.0, None, low_open=True)
        self._client: Any = None
        self._executor: cf.Executor | None = None

    def __enter__(self) -> cf.Executor:
        if self.scheduler:
            self._client = self._connect()
            self._executor = self._client.get_executor(pure=False)
        elif self.workers == 1:
            self._executor = _InlineExecutor()
        else:
            import multiprocessing

            self._executor = cf.ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_worker_init, initargs=(os.getpid(),),
            )
        return self._executor

    def _probe(self) -> None:
        """A TCP scheduler sends its handshake as soon as it accepts: wait for its first byte within
        ``connect_timeout`` (a server that accepts and never answers would hang the Dask client)."""
        scheme, host, port = check_scheduler_address(str(self.scheduler))
        if scheme != "tcp" or port is None:
            return
        try:
            with socket.create_connection((host, port), timeout=self.connect_timeout) as sock:
                sock.settimeout(self.connect_timeout)
                if not sock.recv(1):
                    raise OSError("the connection was closed without a handshake")
        except (OSError, TimeoutError) as exc:
            what = "timed out" if isinstance(exc, (TimeoutError, socket.timeout)) else str(exc)
            raise SchedulerUnreachableError(
                f"no Dask scheduler answered at {self.scheduler} within {self.connect_timeout:g} s "
                f"(is `dask scheduler` running there, and the address right?): {what}"
            ) from None

    def _connect(self) -> Any:
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - optional dependency
            raise ValueError("scheduler needs dask[distributed]: pip install 'dask[distributed]'") from exc
        self._probe()
        try:
            client = Client(self.scheduler, timeout=self.connect_timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerUnreachableError(
                f"no Dask scheduler answered at {self.scheduler} within {self.connect_timeout:g} s "
                f"(is `dask scheduler` running there, and the address right?): {exc}"
            ) from None
        try:
            client.wait_for_workers(1, timeout=self.worker_timeout)
        except (OSError, TimeoutError):
            client.close()
            raise SchedulerUnreachableError(
                f"the Dask scheduler at {self.scheduler} has no worker after {self.worker_timeout:g} s "
                "(start one: `dask worker ADDRESS`)"
            ) from None
        return client

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        stopping = exc_type is not None and issubclass(exc_type, (KeyboardInterrupt, SystemExit))
        if self._executor is not None:
            if stopping and isinstance(self._executor, cf.ProcessPoolExecutor):
                stop_pool(self._executor)
            else:  # Dask's executor cancels its futures on shutdown(wait=False)
                self._executor.shutdown(wait=not stopping)
        if self._client is not None:
            with contextlib.suppress(Exception):
                self._client.close()
