"""Kernels: plain Python functions over arrays that Numba compiles, or that run as they are.

A kernel is an ordinary function of numbers and numpy arrays (float64, int64, bool),
marked with :func:`kernel`. It is written once, in a module of kernels, and can run
two ways (the *engine*):

- ``"python"``: the module itself, imported as usual. Slow, readable, steppable in a
  debugger: the reference.
- ``"numba"``: the same source compiled by Numba (``njit(cache=True)``). The module's
  source is executed a second time into a namespace of its own, every kernel in it is
  wrapped by ``njit``, and every kernel it imported from another kernel module is
  replaced by that module's compiled twin, so compiled kernels call compiled kernels.
  Only the kernels marked ``@kernel(entry=True)``, the ones the kit calls from Python, are
  compiled with Numba's wrappers for calls from Python; the others are compiled for calls
  from kernels alone (a Python call of one still works, through a twin: :func:`kernel`).

``kernels(module, engine)`` returns the namespace to call: for ``"python"`` the
module, for ``"numba"`` its compiled twin (made once per process; Numba's on-disk
cache makes the next process start in a second or two). Random numbers never come
from inside a kernel: callers draw them with a numpy Generator and pass them in, so
both engines consume the same streams and give the same results (to the last bits
where the order of floating-point operations is the same).

Numba's cache knows a file's own source but not the kernels it calls from other
files, nor the constants it imports; so the cache lives in a folder named after a
hash of the sources of the module, of every kernel module it depends on and of
every module of the package they import from, and of this file (``KEEPAWAY_NUMBA_CACHE`` sets
the parent folder; by default ``~/.cache/keepaway_lite/numba``). The folders of other versions
of a module's kernels are removed once unused for :data:`CACHE_KEEP_DAYS` (:func:`prune_cache`).

Processes that share that folder compile one family of kernels at a time (:func:`compile_lock`):
a kernel called from Python with argument types this process has not compiled yet is compiled,
or loaded from the cache, under a lock file of its family in the folder (:func:`lock_family`:
the Keepaway kernels, which call each other, are one family; the grid world's another). The
first process compiles and saves; one that needed the same kernels meanwhile waits, then loads
them (a second or two) instead of compiling them beside it on the same cores (the two workers of
a run, pytest's workers and the notebooks' kernels all start cold on a fresh clone), while a
process that needs another family's kernels compiles them at once.

The first compile of an entry can use two processors (:func:`compile_ahead`): an entry marked
``@kernel(entry=True, ahead=...)`` names a plain function that lists the kernels it calls, in two
halves; when the entry is not in the cache, a helper process compiles one half into the cache
while this process compiles the other, and then the entry links both (``play_run``: the cycle
here, the team's learning kernels in the helper; the first compile about a third shorter).

Why one module: marking a kernel, making a module's compiled twin, naming its cache folder, the
compile lock and the helper of a first compile are one path, from a module of plain functions to
compiled code that other processes reuse; each step reads the tables the others keep (the twins,
the cache folder, the lock's depth).
"""
from __future__ import annotations

import contextlib
import hashlib
import importlib
import inspect
import os
import sys
import threading
import time
import types
from pathlib import Path
from typing import Any, Callable, Iterator, TypeVar, overload

ENGINES: tuple[str, ...] = ("numba", "python")
"""Choices of ``engine``: compiled by Numba, or the plain Python reference."""

F = TypeVar("F", bound=Callable[..., Any])

_lock = threading.RLock()
_compiled: dict[str, types.ModuleType] = {}
_twins: dict[tuple[str, str], Any] = {}  # (module, name) of a plain kernel -> its dispatcher
_python_twins: dict[tuple[str, str], Any] = {}  # (module, name) of a kernel not an entry -> its twin for Python's calls
_lock_depth = 0  # compile_lock entered and not left in this process (under _lock)

#: Seconds a process waits for another one's compile before it compiles beside it.
COMPILE_LOCK_WAIT = 600.0

#: Numba options every kernel is compiled with. ``error_model="numpy"``: a float division (or
#: modulo) by zero gives inf or nan, as numpy does, where Numba's default ("python") tests the
#: divisor before every division to raise ZeroDivisionError. The kit's episodes never divide by
#: zero, so the results are the same; the code is smaller (the first compile shorter) and faster.
NJIT_OPTIONS: dict[str, Any] = {"error_model": "numpy"}

#: Days the compiled cache of another version of a kernel module is kept unused: each edit of the
#: kernels' sources (or of this file) compiles into a new folder, and a process that compiles the
#: module removes that module's folders unused for longer (:func:`prune_cache`).
CACHE_KEEP_DAYS = 30.0

#: The file in a cache folder whose modification time says when a process last used the folder.
USED_STAMP = "last-used"


@overload
def kernel(fn: F, *, entry: bool = False, ahead: str | None = None) -> F: ...


@overload
def kernel(fn: None = None, *, entry: bool = False, ahead: str | None = None) -> Callable[[F], F]: ...


def kernel(fn: F | None = None, *, entry: bool = False, ahead: str | None = None) -> F | Callable[[F], F]:
    """Mark ``fn`` as a kernel (it is returned unchanged: in Python it runs as written):
    ``@kernel``, or ``@kernel(entry=True)`` for a kernel that the kit calls from Python.

    Compiled, an entry kernel gets Numba's two wrappers that let Python call it (they unbox
    every argument); any other kernel is compiled for calls from kernels only, without them,
    which makes the first compile about a seventh shorter. Python may still call one (a test, a
    student's cell): the call goes to a twin compiled with the wrappers, made on its first call
    (:func:`python_twins` lists them), so it is right, only slower the first time.

    ``ahead`` (an entry only) names a plain function of the same module that, given the entry's
    arguments, says which kernels it calls with which arguments, in two lists: when the entry is
    not in the cache, the first list is compiled in this process while a helper process compiles
    the second into the cache, and only then the entry itself (:func:`compile_ahead`)."""
    if ahead is not None and not entry:
        raise ValueError(f"ahead={ahead!r} is for an entry kernel: pass entry=True as well")

    def mark(f: F) -> F:
        f.__keepaway_kernel__ = True  # type: ignore[attr-defined]
        f.__keepaway_entry__ = bool(entry)  # type: ignore[attr-defined]
        f.__keepaway_ahead__ = ahead  # type: ignore[attr-defined]
        return f
    return mark if fn is None else mark(fn)


def borrowed(a: Any) -> Any:
    """``a`` itself; in compiled code, ``a`` without its owner: the same data, shape and strides,
    and no reference count (Numba's ``meminfo`` null).

    Compiled code counts the references to an array it holds: each call of a kernel from another
    takes a count of every array it is handed and gives it back, each view of an array takes one.
    The counts are atomic instructions, which wait for the memory operations before them, and the
    cycle's kernels hand on 6 to 20 arrays a call: measured, about a fifth of a learning run's time.
    An entry kernel whose arrays are all its caller's for the whole call (Python holds them until it
    returns) can borrow them once, at its top, so that nothing under it counts (``play_run``).

    The rule that makes it safe: a borrowed array, or a view of one, is used only inside the call
    that borrowed it; it is never returned, stored, or given to anything that outlives the call. An
    array a kernel makes (``np.zeros``) is not borrowed: it owns its memory and is counted as usual.
    In Python (the reference engine) the function does nothing; what compiles it is
    :func:`_register_intrinsics`."""
    return a


def local_array(shape: Any, dtype: Any) -> Any:
    """``np.empty(shape, dtype)`` (an int or a pair; np.float64, np.int64 or np.bool_), for a kernel's
    scratch that lives only while the kernel runs: compiled, it is on the kernel's stack, with
    no heap allocation and no reference count (a cycle made about 15 to 20 small arrays: each a
    malloc and a free, and counts for every call it was handed to).

    The rule, as for :func:`borrowed`: it is used only inside the kernel that made it (and the
    kernels it calls), never returned or stored; its values are undefined until written, as
    ``np.empty``'s; and it is small (a few players' or grid points' numbers: the stack is a few
    megabytes), made outside the kernel's loops (each one is freed only when the kernel returns)."""
    import numpy as np

    return np.empty(shape, dtype)


_intrinsics_registered = False


def _register_intrinsics() -> None:
    """Give Numba its implementation of :func:`borrowed` (once, before the first kernel compiles)."""
    global _intrinsics_registered
    if _intrinsics_registered:
        return
    from llvmlite.ir import Constant as ir_constant
    from numba.core import cgutils
    from numba.core import types as nb_types
    from numba.extending import intrinsic
    from numba.extending import overload as nb_overload

    @intrinsic
    def without_owner(typingctx: Any, a: Any) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            view = context.make_array(sig.args[0])(context, builder, value=args[0])
            view.meminfo = cgutils.get_null_value(view.meminfo.type)
            view.parent = cgutils.get_null_value(view.parent.type)
            return view._getvalue()
        return a(a), codegen

    @nb_overload(borrowed)
    def borrowed_array(a):  # type: ignore[no-untyped-def]  # (Numba matches the names and annotations of both)
        if not isinstance(a, nb_types.Array):
            return None

        def implementation(a):  # type: ignore[no-untyped-def]
            return without_owner(a)
        return implementation

    def element_type(dtype: Any) -> Any:
        if isinstance(dtype, nb_types.NumberClass):
            return dtype.instance_type
        return None

    def dimensions(shape: Any) -> int | None:
        if isinstance(shape, nb_types.Integer):
            return 1
        if isinstance(shape, nb_types.UniTuple) and isinstance(shape.dtype, nb_types.Integer):
            return shape.count
        return None

    @intrinsic
    def on_stack(typingctx: Any, shape: Any, dtype: Any) -> Any:
        element, ndim = element_type(dtype), dimensions(shape)
        if element is None or ndim is None:
            return None
        array_type = nb_types.Array(element, ndim, "C")

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            intp = context.get_value_type(nb_types.intp)
            sizes = (cgutils.unpack_tuple(builder, args[0], ndim) if ndim > 1 else [args[0]])
            sizes = [context.cast(builder, v, sig.args[0].dtype if ndim > 1 else sig.args[0], nb_types.intp)
                     for v in sizes]
            item = context.get_data_type(element)
            itemsize = context.get_abi_sizeof(item)
            count = ir_constant(intp, 1)
            for v in sizes:
                count = builder.mul(count, v)
            data = builder.alloca(item, size=count)
            strides = []
            step = ir_constant(intp, itemsize)
            for v in reversed(sizes):
                strides.insert(0, step)
                step = builder.mul(step, v)
            view = context.make_array(array_type)(context, builder)
            context.populate_array(view, data=data, shape=cgutils.pack_array(builder, sizes, ty=intp),
                                   strides=cgutils.pack_array(builder, strides, ty=intp),
                                   itemsize=ir_constant(intp, itemsize), meminfo=None)
            return view._getvalue()
        return array_type(shape, dtype), codegen

    @nb_overload(local_array, inline="always")  # the stack is the kernel's own, not a helper's
    def local_array_on_stack(shape, dtype):  # type: ignore[no-untyped-def]
        if element_type(dtype) is None or dimensions(shape) is None:
            return None

        def implementation(shape, dtype):  # type: ignore[no-untyped-def]
            return on_stack(shape, dtype)
        return implementation

    _intrinsics_registered = True


def is_kernel(obj: Any) -> bool:
    """Whether ``obj`` is a function marked by :func:`kernel`."""
    return isinstance(obj, types.FunctionType) and getattr(obj, "__keepaway_kernel__", False)


def is_entry(obj: Any) -> bool:
    """Whether ``obj`` is a kernel marked ``@kernel(entry=True)`` (one the kit calls from Python)."""
    return is_kernel(obj) and getattr(obj, "__keepaway_entry__", False)


def check_engine(engine: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`, else ValueError naming the choices."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(map(repr, ENGINES))}, got {engine!r}")
    return engine


def numba_available() -> bool:
    """Whether Numba can be imported here."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def jit_disabled() -> bool:
    """Whether Numba's own switch ``NUMBA_DISABLE_JIT`` is on: its ``njit`` then hands functions back
    uncompiled, so :func:`kernels` gives the module itself for either engine (the same episodes)."""
    try:
        from numba.core import config
    except ImportError:
        return False
    return bool(config.DISABLE_JIT)


def kernels(module: str, engine: str = "numba") -> Any:
    """The kernels of ``module`` (a dotted module name) for ``engine``: the module itself
    (``"python"``, or any engine under ``NUMBA_DISABLE_JIT``: :func:`jit_disabled`) or its compiled
    twin (``"numba"``), an object with the same names."""
    check_engine(engine)
    if engine == "python" or jit_disabled():
        return importlib.import_module(module)
    with _lock:
        ns = _compiled.get(module)
        if ns is None:
            ns = _compile(module)
        return ns


def _dependencies(mod: types.ModuleType) -> list[str]:
    """The other kernel modules whose kernels ``mod`` imported."""
    deps = []
    for obj in vars(mod).values():
        if is_kernel(obj) and obj.__module__ != mod.__name__ and obj.__module__ not in deps:
            deps.append(obj.__module__)
    return deps


def _package_imports(mod: types.ModuleType) -> list[str]:
    """The modules of this package that ``mod``'s source imports from (constants included:
    a kernel reads the layout's indices as compile-time numbers)."""
    import ast

    package = __name__.split(".")[0]
    names = []
    for node in ast.walk(ast.parse(Path(inspect.getfile(mod)).read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == package:
            names.append(node.module)
        elif isinstance(node, ast.Import):
            names += [a.name for a in node.names if a.name.split(".")[0] == package]
    return [n for n in names if n != __name__]


def source_hash(module: str) -> str:
    """SHA-256 (first 16 hex digits) of the sources of ``module``, of every kernel module it
    depends on, transitively, and of every module of the package those import from (the
    layout's constants), in a fixed order; and of this file (how they are compiled:
    :data:`NJIT_OPTIONS`, the wrappers), which Numba's own cache index does not know."""
    seen: list[str] = []

    def walk(name: str) -> None:
        if name in seen:
            return
        seen.append(name)
        mod = importlib.import_module(name)
        for dep in _dependencies(mod) + _package_imports(mod):
            walk(dep)

    walk(module)
    h = hashlib.sha256()
    for name in sorted(seen):
        h.update(name.encode())
        h.update(Path(inspect.getfile(importlib.import_module(name))).read_bytes())
    h.update(Path(__file__).read_bytes())
    return h.hexdigest()[:16]


def cache_root() -> Path:
    """Parent folder of the compiled kernels' caches (``KEEPAWAY_NUMBA_CACHE`` or the user's cache)."""
    env = os.environ.get("KEEPAWAY_NUMBA_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or (Path.home() / ".cache")
    return Path(base) / "keepaway_lite" / "numba"


def _compile(module: str) -> types.ModuleType:
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - numba is a dependency
        raise ImportError(
            "engine 'numba' needs the numba package (pip install numba); engine='python' runs "
            "the same kernels uncompiled") from None
    _register_intrinsics()
    plain = importlib.import_module(module)
    for dep in _dependencies(plain):
        if dep not in _compiled:
            _compile(dep)
    path = inspect.getfile(plain)
    code = compile(Path(path).read_text(encoding="utf-8"), path, "exec")
    twin_name = f"{module}.__numba__"
    twin_module = types.ModuleType(twin_name)
    twin_module.__file__ = path
    sys.modules[twin_name] = twin_module  # Numba's cache finds a kernel's globals by module name
    ns = twin_module.__dict__
    exec(code, ns)
    cache_dir = cache_root() / f"{module.rsplit('.', 1)[-1]}-{source_hash(module)}"
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        cacheable = os.access(cache_dir, os.W_OK)
    except OSError:
        cacheable = False
    if cacheable:
        prune_cache(cache_dir)
    family = lock_family(module)
    for name, obj in list(ns.items()):
        if not is_kernel(obj):
            continue
        if obj.__module__ == twin_name:
            if is_entry(obj):
                ahead = getattr(obj, "__keepaway_ahead__", None)
                ns[name] = _under_compile_lock(_njit(obj, cache_dir if cacheable else None), family,
                                               ns[ahead] if ahead is not None and cacheable else None)
            else:
                ns[name] = _inner_kernel(module, obj, family, cache_dir if cacheable else None)
            _twins[(module, name)] = ns[name]
        else:  # a kernel imported from another kernel module: call its compiled twin
            ns[name] = _twins[(obj.__module__, obj.__name__)]
    _compiled[module] = twin_module
    return twin_module


def prune_cache(cache_dir: Path, keep_days: float | None = None) -> list[Path]:
    """Mark ``cache_dir`` (a module's compiled cache, ``<module>-<hash>`` in :func:`cache_root`) used
    now, and remove the folders of the same module made by other versions of its kernels (the same
    name, another hash) that no process has used for ``keep_days`` days (default
    :data:`CACHE_KEEP_DAYS`): the time of their :data:`USED_STAMP` file, or of the folder where
    there is none. Returns the folders removed. The cache only saves time, so a folder that cannot
    be read or removed is left as it is."""
    import re
    import shutil

    days = CACHE_KEEP_DAYS if keep_days is None else keep_days
    try:
        (cache_dir / USED_STAMP).touch()
        siblings = list(cache_dir.parent.iterdir())
    except OSError:
        return []
    same_module = re.compile(re.escape(cache_dir.name.rsplit("-", 1)[0]) + "-[0-9a-f]{16}")
    limit = time.time() - days * 86400.0
    removed = []
    for other in siblings:
        if other == cache_dir or not same_module.fullmatch(other.name):
            continue
        try:
            stamp = other / USED_STAMP
            used = (stamp if stamp.exists() else other).stat().st_mtime
            if not other.is_dir() or used >= limit:
                continue
        except OSError:
            continue
        shutil.rmtree(other, ignore_errors=True)
        if not other.exists():
            removed.append(other)
    return removed


def _njit(fn: Callable[..., Any], cache_dir: Path | None, **options: Any) -> Any:
    """``numba.njit(**options)(fn)``, cached in ``cache_dir`` (None: not cached). Numba reads its
    cache folder when the dispatcher is made, so the folder is set around that."""
    import numba
    from numba.core import config as numba_config

    saved = numba_config.CACHE_DIR
    try:
        if cache_dir is not None:
            numba_config.CACHE_DIR = str(cache_dir)
        return numba.njit(cache=cache_dir is not None, **NJIT_OPTIONS, **options)(fn)
    finally:
        numba_config.CACHE_DIR = saved


#: Subfolder of a module's cache folder for the twins that Python's calls of inner kernels compile
#: (they share the inner kernels' file names, so they keep their own index files).
PYTHON_CALLS = "python-calls"


def _inner_kernel(module: str, fn: Callable[..., Any], family: str, cache_dir: Path | None) -> Any:
    """The dispatcher of a kernel that is not an entry: compiled without Numba's CPython and
    C-function wrappers, which only a call from Python uses. Numba still makes it an entry point
    object for each signature, with no function behind it; so none is put in the table Python's
    calls look in (``add_overload`` keeps the compile result for kernels only), every call from
    Python reaches ``_compile_for_args``, and that hands back a twin with the wrappers (made on
    the first such call, cached in :data:`PYTHON_CALLS`), which Numba then calls with the same
    arguments."""
    dispatcher = _njit(fn, cache_dir, no_cpython_wrapper=True, no_cfunc_wrapper=True)

    def add_overload(cres: Any) -> None:
        dispatcher.overloads[tuple(cres.signature.args)] = cres

    def for_python(*args: Any, **kws: Any) -> Any:
        with _lock:
            twin = _python_twins.get((module, fn.__name__))
            if twin is None:
                folder = None if cache_dir is None else cache_dir / PYTHON_CALLS
                if folder is not None:
                    try:
                        folder.mkdir(exist_ok=True)
                    except OSError:
                        folder = None
                twin = _python_twins[(module, fn.__name__)] = _under_compile_lock(_njit(fn, folder), family)
        return twin

    def reduce_ex(protocol: int) -> tuple[Any, tuple[str, str]]:
        # Numba would rebuild the dispatcher elsewhere without the two methods above
        return _compiled_kernel, (module, fn.__name__)

    dispatcher.add_overload = add_overload
    dispatcher._compile_for_args = for_python
    dispatcher.__reduce_ex__ = reduce_ex  # pickle and copy look it up on the instance
    return dispatcher


def _compiled_kernel(module: str, name: str) -> Any:
    """The compiled kernel ``name`` of ``module`` (what a pickled inner kernel loads as)."""
    return getattr(kernels(module, "numba"), name)


def python_twins() -> list[str]:
    """The kernels (``module.name``) that Python has called in this process although they are
    not entries (:func:`kernel`), each through a twin compiled for it: empty after the kit's own
    runs (a test holds it so)."""
    with _lock:
        return sorted(f"{m}.{n}" for m, n in _python_twins)


def lock_family(module: str) -> str:
    """The family of the kernel module ``module`` whose compile lock its kernels take: the package
    when the module lives in a package named ``kernels`` (``keepaway_lite.keepaway.kernels``: its
    modules call each other's kernels, so one compile goes through them all), else the module."""
    package = module.rpartition(".")[0]
    return package if package.rpartition(".")[2] == "kernels" else module


@contextlib.contextmanager
def compile_lock(family: str, wait: float | None = None) -> Iterator[None]:
    """Hold the compile lock of ``family`` (the name :func:`lock_family` gives a kernel module, as
    ``compile_lock(lock_family("keepaway_lite.keepaway.kernels.run"))``) in the cache folder
    (:func:`cache_root`) for the ``with`` block.

    One thread of one process at a time: the block runs under this module's lock, and under an
    exclusive ``flock`` of ``compile-<family>.lock`` in the folder, which the operating system
    releases when the process ends, however it ends. Re-entrant within the thread that holds it
    (a block inside another takes no second file lock, whatever its family: a process holds at
    most one, so two processes cannot each wait for the other's). After
    ``wait`` seconds (default :data:`COMPILE_LOCK_WAIT`) spent waiting for another process the
    block runs without the file lock, as it would have without one; so it does where there is no
    ``fcntl`` (Windows), the folder cannot be written or its file system refuses locks."""
    global _lock_depth
    with _lock:
        outer = contextlib.nullcontext() if _lock_depth else _lock_file(
            COMPILE_LOCK_WAIT if wait is None else wait, family)
        with outer:
            _lock_depth += 1
            try:
                yield
            finally:
                _lock_depth -= 1


@contextlib.contextmanager
def _lock_file(wait: float, family: str) -> Iterator[None]:
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: processes compile side by side
        yield
        return
    try:
        root = cache_root()
        root.mkdir(parents=True, exist_ok=True)
        handle = open(root / f"compile-{family}.lock", "a+b")  # noqa: SIM115 - the with below closes it
    except OSError:
        yield
        return
    with handle:
        deadline = time.monotonic() + wait
        held = False
        while True:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                held = True
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    break
                time.sleep(0.05)
            except OSError:  # a file system without locks (ENOLCK on some NFS mounts): go on without
                break
        try:
            yield
        finally:
            if held:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _under_compile_lock(dispatcher: Any, family: str, ahead: Callable[..., Any] | None = None) -> Any:
    """``dispatcher`` with its compile-on-call step (Numba looks ``_compile_for_args`` up on the
    instance when no compiled version matches the arguments) run under ``family``'s
    :func:`compile_lock`, after :func:`compile_ahead` when the kernel has an ``ahead`` plan. A
    kernel that calls another is compiled with it through Numba's own ``compile``, which takes
    no lock: only a call from Python does."""
    compile_for_args = dispatcher._compile_for_args

    def locked(*args: Any, **kws: Any) -> Any:
        with compile_lock(family):
            if ahead is not None and not kws:
                compile_ahead(dispatcher, ahead, args)
            return compile_for_args(*args, **kws)

    dispatcher._compile_for_args = locked
    return dispatcher


#: Set to ``0`` to compile an entry's calls in its own process only (:func:`compile_ahead`).
COMPILE_AHEAD_VARIABLE = "KEEPAWAY_COMPILE_AHEAD"

#: What the last :func:`compile_ahead` of this process did (empty before one has run): seconds
#: compiling here (``here_s``) and then waiting for the helper (``wait_s``), the helper's exit
#: code (``helper``: None when none was started, -1 when it was stopped), and the kernels each
#: side was given (``here``, ``there``: ``module.name``).
last_ahead: dict[str, Any] = {}


def _processors() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - macOS and Windows have no affinity call
        return os.cpu_count() or 1


def _in_cache(dispatcher: Any, sig: tuple[Any, ...]) -> bool:
    """Whether Numba's cache of ``dispatcher`` holds a compiled version for the argument types
    ``sig`` (its index, read without loading the code). True when that cannot be told: the
    caller then compiles as it would have."""
    try:
        cache = dispatcher._cache
        return cache._index_key(sig, dispatcher.targetctx.codegen()) in cache._cache_file._load_index()
    except Exception:  # noqa: BLE001 - Numba's internals of another version: no compile ahead
        return True


def _name(dispatcher: Any) -> tuple[str, str]:
    """(module, name) of the compiled kernel ``dispatcher``."""
    return dispatcher.py_func.__module__.removesuffix(".__numba__"), dispatcher.py_func.__name__


def _job(dispatcher: Any, args: tuple[Any, ...]) -> tuple[str, str, tuple[Any, ...]]:
    """(module, name, argument types) of a call of the compiled kernel ``dispatcher``."""
    return (*_name(dispatcher), tuple(dispatcher.typeof_pyval(a) for a in args))


#: The helper process of :func:`compile_ahead`: the package's folder first on its path, then
#: :func:`_compile_jobs` over the jobs pickled on its standard input.
_HELPER = ("import pickle, sys; root, jobs = pickle.load(sys.stdin.buffer); sys.path.insert(0, root); "
           "from keepaway_lite import _jit; _jit._compile_jobs(jobs)")


def compile_ahead(dispatcher: Any, ahead: Callable[..., Any], args: tuple[Any, ...]) -> None:
    """Before an entry kernel is compiled for ``args``: if its cache does not hold it, compile the
    kernels it calls in two processes at once (a machine has two cores or more).

    ``ahead(*args)`` returns ``(here, there)``, two lists of ``(kernel, arguments)``: the calls the
    entry makes, with arguments of the types it passes. A helper process (this Python, the same
    package, the same cache folder) compiles the calls of ``there`` into Numba's cache while this
    one compiles those of ``here``; once the helper is done the entry is compiled, and Numba loads
    the helper's kernels from the cache instead of compiling them again. The compiled code is
    what one process would have made; a helper that fails or is stopped costs only time (this
    process compiles what is missing). Without a second core, with ``KEEPAWAY_COMPILE_AHEAD=0``,
    or when the entry is cached, both lists are left to the entry's own compile."""
    import pickle
    import subprocess

    if os.environ.get(COMPILE_AHEAD_VARIABLE, "1") == "0" or _processors() < 2 or not sys.executable:
        return
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        if sig in dispatcher.overloads or _in_cache(dispatcher, sig):
            return
        here, there = ahead(*args)
        mine = [(k, tuple(k.typeof_pyval(x) for x in a)) for k, a in here]
        jobs = [_job(k, a) for k, a in there]
        payload = pickle.dumps((str(Path(__file__).resolve().parent.parent), jobs))
        names = ([".".join(_name(k)) for k, _ in mine], [f"{m}.{n}" for m, n, _ in jobs])
    except Exception:  # noqa: BLE001 - arguments or a plan that do not fit: the entry compiles alone
        return
    last_ahead.clear()
    last_ahead.update(here=names[0], there=names[1], helper=None, here_s=0.0, wait_s=0.0)
    t0 = time.perf_counter()
    with _saves_deferred():
        try:
            helper = subprocess.Popen([sys.executable, "-c", _HELPER], stdin=subprocess.PIPE,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        except (OSError, ValueError):  # no process to be had: the entry compiles alone
            return
        try:
            assert helper.stdin is not None
            helper.stdin.write(payload)
            helper.stdin.close()
            for k, sig_k in mine:  # a kernel that does not compile raises here, as in the entry's compile
                k.compile(sig_k)
            t1 = time.perf_counter()
            last_ahead["here_s"] = t1 - t0
            helper.wait(timeout=COMPILE_LOCK_WAIT)
            last_ahead["wait_s"] = time.perf_counter() - t1
            last_ahead["helper"] = helper.returncode
        except (OSError, subprocess.TimeoutExpired):  # the helper gone or hung: this process compiles the rest
            pass
        finally:
            if helper.poll() is None:  # this process was interrupted, or the helper hangs
                helper.kill()
                helper.wait()
                last_ahead["helper"] = -1


class _DeferredSaves:
    """A dispatcher's Numba cache that keeps the versions it is asked to save (:func:`_saves_deferred`
    saves them at its end) and reads as the cache it stands for."""

    def __init__(self, cache: Any) -> None:
        self.cache = cache
        self.saves: list[tuple[Any, Any]] = []

    def save_overload(self, sig: Any, data: Any) -> None:
        self.saves.append((sig, data))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.cache, name)


@contextlib.contextmanager
def _saves_deferred() -> Iterator[None]:
    """While the helper of :func:`compile_ahead` writes to the cache, this process only reads it:
    Numba updates a kernel's cache index by reading it, adding an entry and writing it back, so two
    processes saving versions of one kernel at once (a kernel both halves call) could each number
    its file 1 and leave the index naming the other's code. What this process compiles meanwhile
    is saved when the block ends, after the helper."""
    with _lock:
        held = [(d, d._cache) for d in _twins.values() if not isinstance(d._cache, _DeferredSaves)]
        for d, cache in held:
            d._cache = _DeferredSaves(cache)
    try:
        yield
    finally:
        with _lock:
            for d, cache in held:
                deferred, d._cache = d._cache, cache
                for sig, data in deferred.saves:
                    cache.save_overload(sig, data)


def _compile_jobs(jobs: list[tuple[str, str, tuple[Any, ...]]]) -> None:
    """The helper process of :func:`compile_ahead`: each kernel compiled for its argument types,
    into the cache."""
    for module, name, sig in jobs:
        getattr(kernels(module, "numba"), name).compile(sig)


def warm(module: str, warmup: Callable[[Any], None] | None = None) -> None:
    """Compile (or load from the cache) ``module``'s kernels now, by calling ``warmup(ns)``."""
    ns = kernels(module, "numba")
    if warmup is not None:
        warmup(ns)


__all__ = ["ENGINES", "kernel", "borrowed", "local_array", "is_kernel", "is_entry", "python_twins", "check_engine", "kernels",
           "jit_disabled", "numba_available", "source_hash", "cache_root", "prune_cache", "compile_lock", "lock_family",
           "compile_ahead", "last_ahead", "warm"]
