"""keepaway_lite._jit: kernels run as Python or compiled, and the compiled cache follows every source."""
from __future__ import annotations

import contextlib
import types

import pytest

from keepaway_lite import _jit


def test_both_engines_run_the_same_kernel():
    k_py = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "python")
    k_nb = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "numba")
    for a in (-541.0, -180.0, 0.0, 180.0, 359.5, 720.25):
        assert k_py.normalize_angle(a) == k_nb.normalize_angle(a)
    assert k_py.hyp(3.0, 4.0) == k_nb.hyp(3.0, 4.0) == 5.0
    assert type(k_nb.hyp).__name__ == "CPUDispatcher" and not hasattr(k_py.hyp, "py_func")


@pytest.mark.parametrize("edited", ["keepaway_lite.keepaway.kernels.layout", "keepaway_lite._jit"])
def test_the_cache_folder_follows_the_constants_a_kernel_imports_and_how_it_is_compiled(monkeypatch, edited):
    """A kernel reads the layout's indices as compile-time numbers, and _jit.py sets the options it
    is compiled with (which Numba's cache index does not record): an edit of either file (no kernel
    in them) must change the hash that names the compiled cache's folder, or a stale cache would
    run with the old numbers or options."""
    import importlib
    from pathlib import Path

    module = "keepaway_lite.keepaway.kernels.cycle"
    before = _jit.source_hash(module)
    real = Path.read_bytes
    path = Path(importlib.import_module(edited).__file__)

    def read_bytes(self):
        data = real(self)
        return data + b"\n# edited\n" if self == path else data

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    assert _jit.source_hash(module) != before


def test_a_kernel_that_is_not_an_entry_is_compiled_without_wrappers_and_python_calls_a_twin():
    """An inner kernel's dispatcher has no CPython wrapper (a call from Python to its entry point
    would jump to nothing), so Python's call goes to a twin with one, listed by python_twins; an
    entry kernel is one dispatcher with the wrappers, for Python and kernels alike. A pickled
    inner kernel loads as the compiled kernel of its name (Numba's own reduction would rebuild it
    without the detour)."""
    import copy
    import pickle

    import numpy as np

    k_py = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "python")
    k_nb = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "numba")
    assert not _jit.is_entry(k_py.normalize_angle) and _jit.is_entry(k_py.clear_commands)
    assert k_nb.normalize_angle.targetoptions["no_cpython_wrapper"] is True
    assert "no_cpython_wrapper" not in k_nb.clear_commands.targetoptions
    assert k_nb.normalize_angle(-541.0) == k_py.normalize_angle(-541.0) == 179.0
    assert k_nb.normalize_angle(3.5) == 3.5  # a second call: through the twin again, not the empty table
    assert "keepaway_lite.keepaway.kernels.physics.normalize_angle" in _jit.python_twins()
    assert "keepaway_lite.keepaway.kernels.physics.clear_commands" not in _jit.python_twins()
    assert pickle.loads(pickle.dumps(k_nb.normalize_angle)) is k_nb.normalize_angle
    assert copy.deepcopy(k_nb.normalize_angle) is k_nb.normalize_angle
    kind, val, acc = np.ones(3, dtype=np.int64), np.ones(3), np.ones(2)
    k_nb.clear_commands(kind, val, acc)
    assert not kind.any() and not val.any() and not acc.any()
    assert "keepaway_lite.keepaway.kernels.physics.clear_commands" not in _jit.python_twins()


#: A fresh process plays what the kit plays (a learning run of episodes, from scratch and
#: reusing; one episode of the kernels' team; one of hand-coded Python agents, cycle by cycle;
#: Gymnasium's env; the skills' and the features' functions; the grid world's runs from scratch,
#: with pi-reuse and with PRQ) and prints the inner kernels it called from Python.
ENTRY_CHILD = '''
import json, sys
sys.path.insert(0, sys.argv[1])
import numpy as np
from test_run_episodes import twins
from keepaway_lite import _jit
from keepaway_lite.envs.gymnasium_env import KeepawayGymEnv
from keepaway_lite.keepaway import skills
from keepaway_lite.keepaway.features import keeper_state
from keepaway_lite.keepaway.policies import make_team
from keepaway_lite.lab.training import episode_seed
for task, reuse in (("3v2", False), ("4v3", True)):
    (env, team), _ = twins(task, reuse=reuse)
    env.run_episodes(team, [episode_seed(task, 0, k) for k in range(3)])
    env.reset(seed=1)
    env.run_episode(team)
    env.reset(seed=2)
    env.run_episode(make_team("hand-coded", env.config, np.random.default_rng(0)))
    skills.pass_lane_counts(env), skills.most_open_keeper(env), skills.marking_point(env, 0)
keeper_state([[0, 0], [5, 5], [-5, 3]], [[1, 1], [2, -2]], 0)
gym = KeepawayGymEnv("3v2")
gym.reset(seed=0)
for _ in range(20):
    if gym.step(0)[2]:
        break
from keepaway_lite.course.navigation_demo import learn_library, learn_with_pi_reuse, learn_with_prq
from keepaway_lite.gridworld import GoalTask, GridWorld
world, rng = GridWorld(), np.random.default_rng(0)
library = learn_library(world, [(15, 2)], 20, rng)
learn_with_pi_reuse(GoalTask(world, (18, 1)), library[0], 20, rng, eval_every=10)
learn_with_prq(GoalTask(world, (18, 1)), library, 20, rng, eval_every=10)
print(json.dumps(_jit.python_twins()))
'''


def test_the_kits_own_runs_call_only_entry_kernels_from_python(tmp_path):
    """Every kernel the kit calls from Python is marked an entry: otherwise that call compiles a
    second copy of the kernel and its callees on first use, and pays a detour on every call."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    tests = Path(__file__).resolve().parent
    (tmp_path / "child.py").write_text(ENTRY_CHILD)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tests.parent), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(tmp_path / "child.py"), str(tests)], capture_output=True,
                         text=True, env=env, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


#: Under Numba's switch NUMBA_DISABLE_JIT, engine "numba" plays what engine "python" plays.
DISABLED_CHILD = '''
import numpy as np
from keepaway_lite import _jit
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.lab.protocol import LearnParams
from keepaway_lite.lab.training import episode_seed, make_keepers
assert _jit.jit_disabled()
module = "keepaway_lite.keepaway.kernels.run"
assert _jit.kernels(module, "numba") is _jit.kernels(module, "python")
runs = []
for engine in ("numba", "python"):
    env = KeepawayEnv(KeepawayConfig.for_task("3v2", 25.0, engine=engine), seed=0)
    team = make_keepers(env, LearnParams(), [], [np.random.default_rng(i) for i in range(3)])
    runs.append(env.run_episodes(team, [episode_seed("3v2", 0, k) for k in range(2)]))
assert runs[0] == runs[1] and len(runs[0]) == 2
print("same")
'''


def test_numbas_switch_that_disables_compiling_runs_the_python_engine(tmp_path):
    """NUMBA_DISABLE_JIT=1, Numba's debugging switch, makes njit hand back plain functions; the kit
    then runs its kernels as Python (it had failed on an AttributeError)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "child.py").write_text(DISABLED_CHILD)
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(tmp_path / "child.py")], capture_output=True, text=True,
                         env=env, timeout=600)
    assert out.returncode == 0 and out.stdout.strip() == "same", out.stderr[-3000:]


RATIO_MODULE = '''
from keepaway_lite._jit import kernel


@kernel(entry=True)
def ratio(a, b):
    return a / b, a % b
'''


def test_a_compiled_division_by_zero_gives_what_numpy_gives(tmp_path, monkeypatch):
    """The kernels are compiled with Numba's numpy error model (no test for zero before every
    division): a float division or modulo by zero is inf or nan, as numpy's is, not a raised
    ZeroDivisionError (Numba's default)."""
    import math

    import numpy as np

    (tmp_path / "kl_ratio_kernels.py").write_text(RATIO_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path / "cache"))
    k = _jit.kernels("kl_ratio_kernels", "numba")
    assert k.ratio.targetoptions["error_model"] == "numpy"
    with np.errstate(divide="ignore", invalid="ignore"):
        want = (np.float64(1.5) / np.float64(0.0), np.float64(1.5) % np.float64(0.0))
    got = k.ratio(1.5, 0.0)
    assert got[0] == want[0] == math.inf and math.isnan(got[1]) and math.isnan(want[1])
    assert k.ratio(7.0, 2.0) == (3.5, 1.0)


@contextlib.contextmanager
def allocations():
    """Numba's allocation statistics over the block: its ``alloc``, ``free``, ``mi_alloc`` and
    ``mi_free`` counts made in it (the statistics switched on for the block, as they were after)."""
    from numba.core.runtime import _nrt_python, rtsys

    was_on = _nrt_python.memsys_stats_enabled()
    _nrt_python.memsys_enable_stats()
    counts = types.SimpleNamespace()
    try:
        before = rtsys.get_allocation_stats()
        yield counts
        after = rtsys.get_allocation_stats()
    finally:
        if not was_on:
            _nrt_python.memsys_disable_stats()
    for field in ("alloc", "free", "mi_alloc", "mi_free"):
        setattr(counts, field, getattr(after, field) - getattr(before, field))


def test_a_borrowed_array_is_the_same_array_with_no_owner_in_compiled_code_and_itself_in_python():
    """borrowed(a) (play_run's arrays): in Python the array itself; compiled, the same memory,
    shape and strides with a null meminfo, so that nothing under it counts references, its views
    borrowed too; writes through it reach the caller's array; an array a kernel makes still owns
    its memory, and what it allocates is freed."""
    import numba
    import numpy as np
    from llvmlite import ir
    from numba.core import types as nb_types
    from numba.extending import intrinsic

    a = np.arange(6.0)
    assert _jit.borrowed(a) is a
    _jit._register_intrinsics()

    @intrinsic
    def meminfo_address(typingctx, x):
        def codegen(context, builder, sig, args):
            ary = context.make_array(sig.args[0])(context, builder, value=args[0])
            return builder.ptrtoint(ary.meminfo, ir.IntType(64))
        return nb_types.int64(x), codegen

    @numba.njit
    def add_one(x, k):
        x[k] += 1.0
        return meminfo_address(x)

    @numba.njit
    def borrow_and_call(x, n):
        b = _jit.borrowed(x)
        made = np.zeros(3)
        seen = 0
        for k in range(n):
            seen |= add_one(b[1:], k % 3)  # a view of a borrowed array, handed on
        return (meminfo_address(x) != 0, meminfo_address(b) == 0, seen == 0, meminfo_address(made) != 0,
                b.shape[0], b.strides[0], b.ctypes.data)

    with allocations() as counts:
        owned, null, views_null, made_owned, n, stride, data = borrow_and_call(a, 30)
    assert owned and null and views_null and made_owned
    assert (n, stride, data) == (6, 8, a.ctypes.data)
    assert a.tolist() == [0.0, 11.0, 12.0, 13.0, 4.0, 5.0]  # 10 adds each to a[1], a[2], a[3]
    assert counts.alloc == counts.free > 0  # the kernel's own array, freed
    assert counts.mi_alloc == counts.mi_free


def test_a_local_array_is_the_kernels_own_scratch_on_the_stack_and_np_empty_in_python():
    """local_array(shape, dtype) (the cycle's scratch): in Python np.empty; compiled, an array of
    the same shape, strides and dtype that kernels read and write as any other, handed on to an
    inner kernel, and made with no heap allocation, in a loop that calls the kernel many times."""
    import numba
    import numpy as np

    plain = _jit.local_array((3, 4), np.int64)
    assert plain.shape == (3, 4) and plain.dtype == np.int64 and plain.flags.c_contiguous
    assert _jit.local_array(5, np.bool_).dtype == np.bool_
    _jit._register_intrinsics()

    @numba.njit
    def fill(grid, row, k):
        for j in range(grid.shape[1]):
            grid[row, j] = k * 100 + row * 10 + j

    @numba.njit
    def scratch_sums(n, m, k):
        grid = _jit.local_array((n, m), np.int64)
        weights = _jit.local_array(n, np.float64)
        flags = _jit.local_array(m, np.bool_)
        flags[:] = False
        for i in range(n):
            fill(grid, i, k)
            weights[i] = 0.5 * i
        flags[m - 1] = True
        return grid.sum(), weights.sum(), flags.sum(), grid.strides, grid.shape, grid[n - 1, m - 1]

    @numba.njit
    def many(calls):
        total = 0
        for k in range(calls):
            total += scratch_sums(7, 3, k)[0]
        return total

    assert scratch_sums(7, 3, 2) == (sum(200 + 10 * i + j for i in range(7) for j in range(3)), 10.5, 1,
                                     (24, 8), (7, 3), 262)
    calls = 100_000  # 230 bytes of stack a call: 23 MB if a loop kept them (the stack is 8 MB)
    want = 21 * 100 * (calls * (calls - 1) // 2) + calls * sum(10 * i + j for i in range(7) for j in range(3))
    with allocations() as counts:
        assert many(calls) == want  # each call its own three arrays: no heap, and the stack given back
    assert counts.alloc == 0 and counts.mi_alloc == 0


def test_the_cycle_allocates_no_arrays():
    """A learning team's cycles (the compiled run) make their scratch with local_array: a run of
    episodes allocates a handful of arrays a call of play_run, not 15 to 20 a cycle."""
    import numpy as np

    from keepaway_lite.lab.bench import learning_speed

    learning_speed("4v3", "numba", 500)
    with allocations() as counts:
        r = learning_speed("4v3", "numba", 5000)
    assert r["compiled_team"]
    assert counts.alloc / r["cycles"] < 0.5, np.round(counts.alloc / r["cycles"], 2)


def test_a_compile_removes_the_caches_of_other_versions_of_its_module_unused_for_a_month(tmp_path, monkeypatch):
    """Each edit of the kernels compiles into a new folder; the compile of a module marks its own
    folder used and removes its module's other folders that nothing used for CACHE_KEEP_DAYS, and
    only those: a recently used version, another module's folder, and a folder not named as the
    kit names them stay."""
    import os
    import time

    (tmp_path / "kl_prune_kernels.py").write_text(LOCKTEST_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    root = tmp_path / "cache"
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(root))
    month = _jit.CACHE_KEEP_DAYS * 86400.0
    now = time.time()

    def folder(name, used=None, stamp=True):
        f = root / name
        (f / "kernels_0").mkdir(parents=True)
        (f / "kernels_0" / "x.nbi").write_bytes(b"old")
        if used is not None:
            if stamp:
                (f / _jit.USED_STAMP).touch()
                os.utime(f / _jit.USED_STAMP, (used, used))
            os.utime(f, (used, used))
        return f

    stale = folder("kl_prune_kernels-" + "a" * 16, now - month - 3600)
    stale_no_stamp = folder("kl_prune_kernels-" + "b" * 16, now - month - 3600, stamp=False)
    recent = folder("kl_prune_kernels-" + "c" * 16, now - month + 3600)
    other_module = folder("kl_other_kernels-" + "d" * 16, now - 2 * month)
    not_ours = folder("kl_prune_kernels-notes", now - 2 * month)
    k = _jit.kernels("kl_prune_kernels", "numba")
    assert k.triple(2) == 6
    own = root / f"kl_prune_kernels-{_jit.source_hash('kl_prune_kernels')}"
    assert (own / _jit.USED_STAMP).stat().st_mtime >= now - 60
    assert not stale.exists() and not stale_no_stamp.exists()
    assert recent.exists() and other_module.exists() and not_ours.exists()
    # the stamp decides, not the folder's age: a folder pruned from is stamped now and stays, and
    # with a shorter keep the version not used since (its stamp set back two months) goes
    os.utime(own / _jit.USED_STAMP, (now - 2 * month, now - 2 * month))
    assert _jit.prune_cache(recent, keep_days=0.5) == [own]
    assert recent.exists() and (recent / _jit.USED_STAMP).stat().st_mtime >= now - 60


def test_an_unknown_engine_is_a_sentence():
    with pytest.raises(ValueError, match=r"engine must be one of 'numba', 'python', got 'jax'"):
        _jit.kernels("keepaway_lite.keepaway.kernels.physics", "jax")


LOCKTEST_MODULE = '''
from keepaway_lite._jit import kernel


@kernel(entry=True)
def triple(x):
    return 3 * x
'''

#: A second process: its kernels namespace made, it says so in the marker file, then calls the kernel
#: and prints the result with the kernel's cache hits and misses (a miss: it compiled the kernel itself).
LOCKTEST_CHILD = '''
import sys
from pathlib import Path
from keepaway_lite import _jit
k = _jit.kernels("kl_locktest_kernels", "numba")
Path(sys.argv[1]).write_text("calling")
r = k.triple(2)
print(r, sum(k.triple.stats.cache_hits.values()), sum(k.triple.stats.cache_misses.values()))
'''


def _locktest_child(tmp_path, monkeypatch):
    """The test kernel module and the second process's script in ``tmp_path``, this process's cache
    folder set to ``tmp_path/cache``; returns the child's command line (its marker file last) and
    environment (the same cache folder, the test module and the repository importable)."""
    import os
    import sys
    from pathlib import Path

    (tmp_path / "kl_locktest_kernels.py").write_text(LOCKTEST_MODULE)
    (tmp_path / "child.py").write_text(LOCKTEST_CHILD)
    cache = tmp_path / "cache"
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(cache))
    monkeypatch.syspath_prepend(str(tmp_path))
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "KEEPAWAY_NUMBA_CACHE": str(cache),
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root), os.environ.get("PYTHONPATH", "")])}
    return [sys.executable, str(tmp_path / "child.py"), str(tmp_path / "calling")], env


def test_a_process_that_needs_a_kernel_another_is_compiling_waits_and_loads_it(tmp_path, monkeypatch):
    """Processes sharing a cache folder compile one at a time: while this one holds the compile
    lock (as it does while compiling), a second process that calls the same kernel waits, then
    loads what this one compiled and saved (a cache hit, no compile of its own)."""
    pytest.importorskip("fcntl", reason="the compile lock is an flock (not on Windows)")
    import subprocess
    import time
    from pathlib import Path

    cmd, env = _locktest_child(tmp_path, monkeypatch)
    marker = Path(cmd[-1])
    with _jit.compile_lock(_jit.lock_family("kl_locktest_kernels")):
        child = subprocess.Popen(cmd, env=env,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 120
            while not marker.exists() and child.poll() is None and time.monotonic() < deadline:
                time.sleep(0.05)
            assert marker.exists(), f"the second process did not get to its call: {child.communicate()}"
            time.sleep(1.0)  # without the lock it compiles its own copy now, in a fraction of a second
            assert child.poll() is None, f"the second process did not wait: {child.communicate()}"
            assert _jit.kernels("kl_locktest_kernels", "numba").triple(2) == 6  # compiled and saved here
        except BaseException:
            child.kill()
            raise
    out, err = child.communicate(timeout=120)
    assert child.returncode == 0, err
    assert out.split() == ["6", "1", "0"], f"result, cache hits, misses of the second process: {out!r}"


def test_the_compile_lock_is_re_entrant_and_gives_up_waiting_after_its_bound(tmp_path, monkeypatch):
    """Within one thread the lock nests; a process that waited ``wait`` seconds for another's lock
    goes on without it (as it would with no lock at all) instead of hanging."""
    fcntl = pytest.importorskip("fcntl", reason="the compile lock is an flock (not on Windows)")
    import time

    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path))
    with _jit.compile_lock("kernels"):  # noqa: SIM117 - one inside the other, on purpose
        with _jit.compile_lock("other", wait=0.0):  # nested: no second file lock, whatever the family
            pass
    tmp_path.mkdir(exist_ok=True)
    with open(tmp_path / "compile-kernels.lock", "a+b") as other:  # another open file, as another process
        fcntl.flock(other, fcntl.LOCK_EX)
        t0 = time.monotonic()
        with _jit.compile_lock("kernels", wait=0.3):
            waited = time.monotonic() - t0
        fcntl.flock(other, fcntl.LOCK_UN)
    assert 0.25 <= waited < 10.0


def test_a_process_compiles_another_familys_kernels_while_one_is_being_compiled(tmp_path, monkeypatch):
    """The lock is per family of kernels: while this process holds the grid world's, a second one
    that needs a kernel of another module compiles it at once (a miss: no wait, no cache hit)."""
    pytest.importorskip("fcntl", reason="the compile lock is an flock (not on Windows)")
    import subprocess

    cmd, env = _locktest_child(tmp_path, monkeypatch)
    with _jit.compile_lock(_jit.lock_family("keepaway_lite.gridworld_kernels"), wait=0.0):
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["6", "0", "1"], f"result, cache hits, misses: {out.stdout!r}"


def test_the_keepaway_kernels_are_one_family_and_the_grid_worlds_another():
    names = ["keepaway_lite.keepaway.kernels.run", "keepaway_lite.keepaway.kernels.skills",
             "keepaway_lite.keepaway.kernels.physics"]
    assert {_jit.lock_family(n) for n in names} == {"keepaway_lite.keepaway.kernels"}
    assert _jit.lock_family("keepaway_lite.gridworld_kernels") == "keepaway_lite.gridworld_kernels"
    assert _jit.lock_family("kl_locktest_kernels") == "kl_locktest_kernels"


def test_a_file_system_that_refuses_locks_compiles_without_one(tmp_path, monkeypatch):
    """Where ``flock`` fails (ENOLCK on an NFS mount without locks), the block runs unlocked."""
    fcntl = pytest.importorskip("fcntl", reason="the compile lock is an flock (not on Windows)")
    import errno

    def refuse(handle, op):
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path))
    monkeypatch.setattr(fcntl, "flock", refuse)
    ran = []
    with _jit.compile_lock("refused", wait=5.0):
        ran.append(True)
    assert ran == [True]


AHEAD_MODULE = '''
from keepaway_lite._jit import kernel


@kernel
def double(x):
    return 2 * x


@kernel(entry=True)
def triple(x):
    return 3 * x


def top_calls(x):
    return [(double, (x,))], [(triple, (x,))]


@kernel(entry=True, ahead="top_calls")
def top(x):
    return double(x) + triple(x)
'''

#: Calls ``top`` and prints its result, the helper's exit code and each kernel's cache hits and misses.
AHEAD_CHILD = '''
import json
from keepaway_lite import _jit
k = _jit.kernels("kl_aheadtest_kernels", "numba")
r = k.top(2)
print(json.dumps({"result": r, "helper": _jit.last_ahead.get("helper"), **{
    name: [sum(getattr(k, name).stats.cache_hits.values()), sum(getattr(k, name).stats.cache_misses.values())]
    for name in ("top", "double", "triple")}}))
'''


def _ahead_child(tmp_path, cache="cache", **env_extra):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "kl_aheadtest_kernels.py").write_text(AHEAD_MODULE)
    (tmp_path / "child.py").write_text(AHEAD_CHILD)
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "KEEPAWAY_NUMBA_CACHE": str(tmp_path / cache), **env_extra,
           "PYTHONPATH": os.pathsep.join([str(tmp_path), str(root), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(tmp_path / "child.py")], capture_output=True, text=True, env=env,
                         timeout=300, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_an_entry_with_an_ahead_plan_has_a_helper_process_compile_half_its_calls_into_the_cache(tmp_path):
    """The first compile of ``top`` (an empty cache): ``double`` is compiled in this process while a
    helper compiles ``triple`` into the cache, and ``top``'s own compile loads ``triple`` from there
    (a hit, no miss). The next process loads all from the cache and starts no helper; with
    KEEPAWAY_COMPILE_AHEAD=0 the first process compiles everything itself, as without a plan."""
    if _jit._processors() < 2:
        pytest.skip("the helper process is only started with a second processor")
    first = _ahead_child(tmp_path, KEEPAWAY_COMPILE_AHEAD="1")  # whatever this process's environment says
    assert first == {"result": 10, "helper": 0, "top": [0, 1], "double": [0, 1], "triple": [1, 0]}
    again = _ahead_child(tmp_path, KEEPAWAY_COMPILE_AHEAD="1")
    assert again == {"result": 10, "helper": None, "top": [1, 0], "double": [0, 0], "triple": [0, 0]}
    alone = _ahead_child(tmp_path, "alone", KEEPAWAY_COMPILE_AHEAD="0")
    assert alone == {"result": 10, "helper": None, "top": [0, 1], "double": [0, 1], "triple": [0, 1]}


def test_ahead_is_for_entry_kernels_and_says_so():
    with pytest.raises(ValueError, match=r"ahead='calls' is for an entry kernel: pass entry=True as well"):
        _jit.kernel(ahead="calls")


#: A learning run whose play_run is compiled here (its callees loaded from the cache or compiled,
#: nothing ahead), then, for each call of play_run_calls' plan: whether play_run asked for it.
PLAN_CHILD = '''
import json
import numpy as np
from numba.core.caching import NullCache
from keepaway_lite import _jit
from keepaway_lite.keepaway.config import KeepawayConfig
from keepaway_lite.keepaway.env import KeepawayEnv
from keepaway_lite.lab.protocol import LearnParams
from keepaway_lite.lab.training import episode_seed, make_keepers
RUN = "keepaway_lite.keepaway.kernels.run"
ns = _jit.kernels(RUN, "numba")
original = ns.play_run
original._cache = NullCache()  # compiled in this process, whatever the cache holds
seen = {}


class Spy:
    def __call__(self, *args):
        if "plan" not in seen:
            seen["plan"] = ns.play_run_calls(*args)
        return original(*args)


env = KeepawayEnv(KeepawayConfig.for_task("3v2", 25.0), seed=0)
team = make_keepers(env, LearnParams(), [], [np.random.default_rng(i) for i in range(3)])
ns.play_run = Spy()
env.run_episodes(team, [episode_seed("3v2", 0, k) for k in range(3)])
ns.play_run = original
plain = _jit.kernels(RUN, "python")
called = sorted(n for n in plain.play_run.__code__.co_names if _jit.is_kernel(getattr(plain, n, None)))
rows = []
for k, args in seen["plan"][0] + seen["plan"][1]:
    sig = tuple(k.typeof_pyval(a) for a in args)
    rows.append([k.py_func.__name__, sig in k.overloads, len(k.overloads)])
print(json.dumps({"called": called, "plan": rows}))
'''


def test_play_runs_plan_names_every_kernel_it_calls_with_the_types_it_passes(tmp_path):
    """``play_run_calls`` is a second statement of what ``play_run`` calls: if the two drifted apart,
    the first compile would compile useless versions ahead (slower, still right). Compiled with its
    plan switched off, ``play_run`` asks each kernel for exactly the version the plan names, and
    the plan names every kernel ``play_run`` calls."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    (tmp_path / "child.py").write_text(PLAN_CHILD)
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "KEEPAWAY_COMPILE_AHEAD": "0",
           "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(tmp_path / "child.py")], capture_output=True, text=True, env=env,
                         timeout=900, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert sorted(name for name, _, _ in got["plan"]) == got["called"]
    assert all(asked and versions == 1 for _, asked, versions in got["plan"]), got["plan"]


def test_while_a_helper_compiles_this_process_saves_what_it_compiles_only_afterwards(tmp_path, monkeypatch):
    """Numba updates a kernel's cache index by reading, adding and writing it back, so two processes
    saving versions of one kernel at once could leave the index naming the other's code: during the
    helper's work this process's compiles go into its cache only at the end, and then they do."""
    import sys

    (tmp_path / "kl_deferred_kernels.py").write_text(LOCKTEST_MODULE)
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path / "cache"))
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        k = _jit.kernels("kl_deferred_kernels", "numba")
        with _jit._saves_deferred():
            assert k.triple(2) == 6
            assert not list((tmp_path / "cache").rglob("*.nbi")), "saved while the helper could be writing"
        assert len(list((tmp_path / "cache").rglob("*.nbi"))) == 1  # triple's index, with its version
        assert not isinstance(k.triple._cache, _jit._DeferredSaves)
    finally:
        sys.modules.pop("kl_deferred_kernels", None)


def test_an_entry_whose_helper_cannot_start_compiles_alone(tmp_path, monkeypatch):
    """No process to be had (a sandbox, a limit on processes): the first compile goes on in this
    process, as without a plan, and gives the same result."""
    import subprocess
    import sys

    if _jit._processors() < 2:
        pytest.skip("the helper process is only started with a second processor")
    (tmp_path / "kl_nohelper_kernels.py").write_text(AHEAD_MODULE)
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("KEEPAWAY_COMPILE_AHEAD", "1")
    _jit.last_ahead.clear()
    monkeypatch.syspath_prepend(str(tmp_path))

    def refuse(*args, **kws):
        raise OSError("no more processes")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    try:
        k = _jit.kernels("kl_nohelper_kernels", "numba")
        assert k.top(2) == 10
        assert _jit.last_ahead["helper"] is None and _jit.last_ahead["here_s"] == 0.0
        assert sum(k.triple.stats.cache_misses.values()) == 1  # compiled here, with top
    finally:
        sys.modules.pop("kl_nohelper_kernels", None)


def test_an_entry_whose_plan_does_not_fit_its_arguments_compiles_alone(tmp_path, monkeypatch):
    """The plan is only a way to a faster first compile: one that raises leaves the entry to compile
    in this process, with no helper, and the entry's result is the same."""
    import sys

    broken = AHEAD_MODULE.replace("    return [(double, (x,))], [(triple, (x,))]", "    raise IndexError(x)")
    assert broken != AHEAD_MODULE
    (tmp_path / "kl_badplan_kernels.py").write_text(broken)
    monkeypatch.setenv("KEEPAWAY_NUMBA_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("KEEPAWAY_COMPILE_AHEAD", "1")
    monkeypatch.syspath_prepend(str(tmp_path))
    _jit.last_ahead.clear()
    try:
        k = _jit.kernels("kl_badplan_kernels", "numba")
        assert k.top(2) == 10
        assert _jit.last_ahead == {}
    finally:
        sys.modules.pop("kl_badplan_kernels", None)
