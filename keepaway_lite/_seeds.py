"""numpy's ``SeedSequence`` for many seeds at once: a run's episode seeds and their Generators.

A learning trial starts every episode from a seed of its own: ``episode_seed(task, seed, k)``
(:func:`keepaway_lite.lab.training.episode_seed`) hashes the trial's seed and the episode's
index with ``np.random.SeedSequence``, and the env resets from ``np.random.default_rng(seed)``,
which hashes that seed again into the state of a PCG64 generator. numpy does each hash in about
7 microseconds of Python-level work, two an episode: about a twentieth of a compiled 4v3
episode. The hash itself is a few hundred operations on 32-bit words, so here it is a kernel
over all the episodes of a run at once (:func:`seed_words`), numpy's algorithm step for step
(``numpy/random/bit_generator.pyx``: ``hashmix``, ``mix``, ``mix_entropy``, ``generate_state``),
and :func:`pcg64_state` turns its words into the generator's state as ``PCG64`` seeds itself
(``pcg64_set_seed``: two steps of its 128-bit LCG). ``tests/test_seeds.py`` holds both to
numpy's own, bit for bit.

The kernel's numbers are 32-bit words held in int64: every product is masked to its low 32 bits,
which two's complement arithmetic gets right however a 64-bit product wraps, so the compiled
kernel and the plain Python one (the words read as Python ints: exact, then the mask) give the
same words.
"""
from __future__ import annotations

import numpy as np

from keepaway_lite._jit import kernel, kernels, numba_available

MASK32 = 0xFFFFFFFF
INIT_A = 0x43B0D7E5
MULT_A = 0x931E8875
INIT_B = 0x8B51F9DD
MULT_B = 0x58F38DED
MIX_MULT_L = 0xCA01F9DD
MIX_MULT_R = 0x4973F715
XSHIFT = 16
POOL_SIZE = 4
"""numpy's SeedSequence constants (its default pool of four words)."""

PCG64_MULTIPLIER = (2549297995355413924 << 64) | 4865540595714422341
"""PCG_DEFAULT_MULTIPLIER_128, the multiplier of PCG64's 128-bit LCG."""
MASK128 = (1 << 128) - 1


@kernel
def hashmix(value: int, hash_const: int) -> tuple[int, int]:
    """numpy's ``hashmix``: the hashed word and the next hash constant."""
    value ^= hash_const
    hash_const = (hash_const * MULT_A) & MASK32
    value = (value * hash_const) & MASK32
    value ^= value >> XSHIFT
    return value, hash_const


@kernel
def mix(x: int, y: int) -> int:
    """numpy's ``mix`` of two words."""
    result = (MIX_MULT_L * x - MIX_MULT_R * y) & MASK32
    result ^= result >> XSHIFT
    return result


@kernel(entry=True)
def seed_words(entropy: np.ndarray, out: np.ndarray) -> None:
    """Row r of ``out`` (N, n): the n words ``SeedSequence.generate_state(n)`` gives for the
    assembled entropy in row r of ``entropy`` (N, W): the words of its entropy, padded with zeros
    to the pool's size when there is a spawn key, then the spawn key's (:func:`entropy_words`)."""
    width = entropy.shape[1]
    pool = np.zeros(POOL_SIZE, dtype=np.int64)
    for r in range(entropy.shape[0]):
        hash_const = INIT_A
        for i in range(POOL_SIZE):  # the entropy up to the pool's size, then the hash run on with 0
            pool[i], hash_const = hashmix(int(entropy[r, i]) if i < width else 0, hash_const)
        for i_src in range(POOL_SIZE):  # every word mixed into every other
            for i_dst in range(POOL_SIZE):
                if i_src != i_dst:
                    hashed, hash_const = hashmix(int(pool[i_src]), hash_const)
                    pool[i_dst] = mix(int(pool[i_dst]), hashed)
        for i_src in range(POOL_SIZE, width):  # the rest of the entropy into every word
            for i_dst in range(POOL_SIZE):
                hashed, hash_const = hashmix(int(entropy[r, i_src]), hash_const)
                pool[i_dst] = mix(int(pool[i_dst]), hashed)
        hash_const = INIT_B
        for i_dst in range(out.shape[1]):  # generate_state: the pool's words in turn, hashed
            value = int(pool[i_dst % POOL_SIZE]) ^ hash_const
            hash_const = (hash_const * MULT_B) & MASK32
            value = (value * hash_const) & MASK32
            value ^= value >> XSHIFT
            out[r, i_dst] = value


def int_words(n: int) -> list[int]:
    """numpy's 32-bit words of a non-negative int, low word first (``[0]`` for 0)."""
    if n < 0:
        raise ValueError(f"a seed must be a non-negative integer, got {n}")
    if n == 0:
        return [0]
    words = []
    while n > 0:
        words.append(n & MASK32)
        n >>= 32
    return words


def entropy_words(entropy: list[int], spawn_key: list[int]) -> list[int]:
    """SeedSequence's assembled entropy of ``SeedSequence(entropy, spawn_key=spawn_key)``: the
    words of each entropy int, zeros up to the pool's size when there is a spawn key (numpy's
    fix of gh-16539), then the words of each spawn key int."""
    run = [w for v in entropy for w in int_words(v)]
    spawn = [w for v in spawn_key for w in int_words(v)]
    if spawn and len(run) < POOL_SIZE:
        run += [0] * (POOL_SIZE - len(run))
    return run + spawn


def _engine() -> str:
    return "numba" if numba_available() else "python"


def generate_states(rows: list[list[int]], n_words: int) -> list[list[int]]:
    """``SeedSequence`` of each row of assembled entropy words, ``generate_state(n_words)`` (uint32
    words), rows of one width hashed together in one kernel call."""
    k = kernels(__name__, _engine())
    out: list[list[int]] = [[] for _ in rows]
    by_width: dict[int, list[int]] = {}
    for r, row in enumerate(rows):
        by_width.setdefault(len(row), []).append(r)
    for width, which in by_width.items():
        words = np.zeros((len(which), n_words), dtype=np.int64)
        k.seed_words(np.array([rows[r] for r in which], dtype=np.int64).reshape(len(which), width), words)
        for r, w in zip(which, words.tolist()):
            out[r] = w
    return out


def uint64s(words: list[int]) -> list[int]:
    """uint32 words read as little-endian uint64s (``generate_state(n, np.uint64)``)."""
    return [words[2 * j] | (words[2 * j + 1] << 32) for j in range(len(words) // 2)]


def spawned_seeds(entropy: list[int], spawn_prefix: list[int], indices: range) -> list[int]:
    """``int(SeedSequence(entropy, spawn_key=(*spawn_prefix, i)).generate_state(1, np.uint64)[0])``
    for every ``i`` of ``indices`` (one kernel call; an index is one word below 2**32)."""
    if len(indices) == 0:
        return []
    if indices[0] < 0 or indices[-1] < 0 or max(indices[0], indices[-1]) > MASK32:
        rows = [entropy_words(entropy, [*spawn_prefix, i]) for i in indices]
        return [uint64s(w)[0] for w in generate_states(rows, 2)]
    head = entropy_words(entropy, [*spawn_prefix, 0])[:-1]
    rows = np.empty((len(indices), len(head) + 1), dtype=np.int64)
    rows[:, :-1] = head
    rows[:, -1] = indices
    words = np.zeros((len(indices), 2), dtype=np.int64)
    kernels(__name__, _engine()).seed_words(rows, words)
    return (words[:, 0] | (words[:, 1] << 32)).astype(np.uint64).tolist()


def pcg64_state(words: list[int]) -> dict:
    """The state of ``np.random.default_rng(seed)`` from the 8 words of
    ``SeedSequence(seed).generate_state(8)``: ``pcg64_set_seed`` with the first two uint64s as the
    128-bit seed (high, low) and the last two as the increment's, then ``srandom``: state 0, inc
    (seq << 1) | 1, a step, the seed added, a step."""
    w0, w1, w2, w3, w4, w5, w6, w7 = words
    initstate = ((w0 | w1 << 32) << 64) | w2 | w3 << 32
    inc = ((((w4 | w5 << 32) << 64) | w6 | w7 << 32) << 1 | 1) & MASK128
    state = ((inc + initstate) * PCG64_MULTIPLIER + inc) & MASK128  # from state 0: one step is inc
    return {"bit_generator": "PCG64", "state": {"state": state, "inc": inc}, "has_uint32": 0, "uinteger": 0}


def generator_states(seeds: list[int]) -> list[dict]:
    """The state of ``np.random.default_rng(s)`` for every seed ``s`` (0 <= s < 2**64), bit for bit
    (one kernel call for the seeds of two words, the usual case, and one for the others)."""
    if not seeds:
        return []
    if min(seeds) < 1 << 32 or max(seeds) > (1 << 64) - 1:  # not every seed two words: one at a time
        return [pcg64_state(w) for w in generate_states([int_words(s) for s in seeds], 8)]
    big = np.array(seeds, dtype=np.uint64)
    rows = np.empty((len(seeds), 2), dtype=np.int64)
    rows[:, 0] = big & np.uint64(MASK32)
    rows[:, 1] = big >> np.uint64(32)
    words = np.zeros((len(seeds), 8), dtype=np.int64)
    kernels(__name__, _engine()).seed_words(rows, words)
    return [pcg64_state(w) for w in words.tolist()]


__all__ = ["seed_words", "int_words", "entropy_words", "generate_states", "spawned_seeds", "pcg64_state",
           "generator_states"]
