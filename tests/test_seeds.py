"""keepaway_lite._seeds: numpy's SeedSequence and default_rng seeding for many seeds at once, bit for bit."""
from __future__ import annotations

import zlib

import numpy as np
import pytest

from keepaway_lite import _jit, _seeds
from keepaway_lite.lab.training import episode_seed, episode_seeds

EDGE_SEEDS = [0, 1, 5, 2**31, 2**32 - 1, 2**32, 2**32 + 1, 2**63, 2**64 - 1, 2**64, 2**70 + 3]


@pytest.mark.parametrize("engine", ["python", "numba"])
def test_the_kernel_hashes_as_numpys_seed_sequence(engine):
    """seed_words of the assembled entropy is SeedSequence(entropy, spawn_key).generate_state(n):
    entropy shorter and longer than the pool, ints of one to three words, with and without a
    spawn key, and more output words than the pool holds."""
    k = _jit.kernels("keepaway_lite._seeds", engine)
    rng = np.random.default_rng(3)
    cases = [([0], []), ([5], []), ([2**40], []), ([1, 2, 3, 4, 5, 6], []), ([7, 2**33], [1, 0]),
             ([0, zlib.crc32(b"4v3")], [2, 17]), ([2**64 - 1, 2**65], [3, 2**32 + 5, 9])]
    cases += [([int(v) for v in rng.integers(0, 2**62, int(rng.integers(1, 7)))],
               [int(v) for v in rng.integers(0, 2**40, int(rng.integers(0, 4)))]) for _ in range(40)]
    for entropy, spawn in cases:
        row = np.array([_seeds.entropy_words(entropy, spawn)], dtype=np.int64)
        for n in (1, 2, 8, 11):
            out = np.zeros((1, n), dtype=np.int64)
            k.seed_words(row, out)
            want = np.random.SeedSequence(entropy, spawn_key=tuple(spawn)).generate_state(n)
            assert out[0].tolist() == want.tolist(), (entropy, spawn, n)


def test_generator_states_are_default_rngs_for_every_kind_of_seed():
    rng = np.random.default_rng(4)
    many = [int(v) for v in rng.integers(2**32, 2**63, 300)] + [int(v) for v in rng.integers(0, 2**32, 20)]
    for seeds in (EDGE_SEEDS, many, many[:300], [2**32 + 9]):
        got = _seeds.generator_states(seeds)
        assert got == [np.random.default_rng(s).bit_generator.state for s in seeds]
    assert _seeds.generator_states([]) == []


def test_episode_seeds_are_episode_seed_of_each_episode():
    for task, seed, stream, first, count in [("3v2", 0, "train", 0, 40), ("4v3", 3, "train", 1000, 32),
                                             ("5v4", 2**40, "eval", 7, 5), ("3v2", 1, "eval", 0, 1),
                                             ("4v3", 2, "train", 2**32 - 2, 4)]:
        want = [episode_seed(task, seed, k, stream) for k in range(first, first + count)]
        assert episode_seeds(task, seed, first, count, stream) == want
    assert episode_seeds("3v2", 0, 5, 0) == []


def test_episode_seeds_refuse_bad_input_with_a_sentence():
    with pytest.raises(ValueError, match="stream must be one of 'train', 'eval', got 'test'"):
        episode_seeds("3v2", 0, 0, 4, "test")
    with pytest.raises(ValueError, match=r"first must be in \[0, inf\), got -1"):
        episode_seeds("3v2", 0, -1, 4)
    with pytest.raises(ValueError, match=r"seed must be in \[0, inf\), got -2"):
        episode_seeds("3v2", -2, 0, 4)


def test_a_runs_generators_are_the_episodes_default_rngs_after_their_rows():
    """The rows of a run are what default_rng(seed).random(row) draws; an episode's Generator, made
    when needed, is default_rng(seed) after that row (state and seed sequence), and the same object
    each time it is asked for (a refill of its noise draws on from it)."""
    from keepaway_lite.keepaway.env import _RunGenerators

    seeds = episode_seeds("4v3", 1, 0, 12) + [0, 2**32 - 1]
    raw = np.empty((len(seeds), 57))
    gens = _RunGenerators(seeds, raw)
    for e, s in enumerate(seeds):
        ref = np.random.default_rng(s)
        np.testing.assert_array_equal(raw[e], ref.random(57))
        g = gens[e]
        assert g is gens[e]
        assert g.bit_generator.state == ref.bit_generator.state
        assert g.bit_generator.seed_seq.entropy == ref.bit_generator.seed_seq.entropy == s
        assert g.random() == ref.random()
