"""keepaway_lite._jit: kernels run as Python or compiled, and the compiled cache follows every source."""
from __future__ import annotations

import pytest

from keepaway_lite import _jit


def test_both_engines_run_the_same_kernel():
    k_py = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "python")
    k_nb = _jit.kernels("keepaway_lite.keepaway.kernels.physics", "numba")
    for a in (-541.0, -180.0, 0.0, 180.0, 359.5, 720.25):
        assert k_py.normalize_angle(a) == k_nb.normalize_angle(a)
    assert k_py.hyp(3.0, 4.0) == k_nb.hyp(3.0, 4.0) == 5.0
    assert type(k_nb.hyp).__name__ == "CPUDispatcher" and not hasattr(k_py.hyp, "py_func")


def test_the_cache_folder_follows_the_constants_a_kernel_imports(monkeypatch):
    """A kernel reads the layout's indices as compile-time numbers: an edit of layout.py (no
    kernel in it) must change the hash that names the compiled cache's folder, or a stale
    cache would run with the old numbers."""
    from pathlib import Path

    import keepaway_lite.keepaway.kernels.layout as layout

    module = "keepaway_lite.keepaway.kernels.cycle"
    before = _jit.source_hash(module)
    real = Path.read_bytes

    def read_bytes(self):
        data = real(self)
        return data + b"\n# edited\n" if self == Path(layout.__file__) else data

    monkeypatch.setattr(Path, "read_bytes", read_bytes)
    assert _jit.source_hash(module) != before


def test_an_unknown_engine_is_a_sentence():
    with pytest.raises(ValueError, match=r"engine must be one of 'numba', 'python', got 'jax'"):
        _jit.kernels("keepaway_lite.keepaway.kernels.physics", "jax")
