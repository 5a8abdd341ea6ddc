"""Inter-task mappings rho (keepaway_lite.mapping): Keepaway by names, grids, validation."""
from __future__ import annotations

import numpy as np
import pytest

from keepaway_lite.keepaway.features import state_variable_names
from keepaway_lite.mapping import (
    Mapping,
    MappedPolicy,
    grid_mapping,
    keepaway_mapping,
    keepaway_state_indices,
    shifted_grid_cells,
)
from keepaway_lite.mdp import Domain, Policy
from keepaway_lite.sarsa import SarsaPolicy
from keepaway_lite.tiles import keepaway_tile_coder


def keepaway_domain(n: int, m: int) -> Domain:
    actions = ("hold",) + tuple(f"pass K{i}" for i in range(2, n + 1))
    return Domain(f"keepaway {n}v{m} 25x25", n, actions, state_names=state_variable_names(n, m))


def random_policy(n: int, m: int, seed: int = 0) -> SarsaPolicy:
    """A 'learned' NvM policy with random weights: every action is chosen somewhere."""
    coder = keepaway_tile_coder(n, m)
    weights = np.random.default_rng(seed).normal(size=(n, coder.n_tiles))
    return SarsaPolicy(keepaway_domain(n, m), coder, weights, name=f"{n}v{m}")


def named_state(names: tuple[str, ...]) -> tuple[np.ndarray, dict[str, float]]:
    """A feature vector whose every entry is distinct and known by name."""
    values = {name: 1.0 + 0.37 * i for i, name in enumerate(names)}
    return np.array([values[n] for n in names]), values


def test_4v3_state_read_by_3v2_names() -> None:
    old, new = keepaway_domain(3, 2), keepaway_domain(4, 3)
    rho = keepaway_mapping(old, new)
    x, by_name = named_state(new.state_names)
    mapped = rho.map_state(x)
    assert mapped.shape == (13,)
    for i, name in enumerate(old.state_names):
        assert mapped[i] == by_name[name], name
    assert mapped[old.state_names.index("min_j d(K3,Tj)")] == by_name["min_j d(K3,Tj)"]
    assert set(rho.dropped()) == {
        "d(K1,K4)", "d(K1,T3)", "d(K4,C)", "d(T3,C)", "min_j d(K4,Tj)", "min_j ang(K4,K1,Tj)",
    }


def test_table_view() -> None:
    rho = keepaway_mapping(keepaway_domain(3, 2), keepaway_domain(4, 3))
    table = rho.table()
    assert len(table) == 13
    assert table[0] == ("d(K1,C)", "d(K1,C)", 0)
    assert ("d(K1,T1)", "d(K1,T1)", 4) in table  # after d(K1,K2..K4) in 4v3
    assert all(old == new and keepaway_domain(4, 3).state_names[j] == new for old, new, j in table)
    assert rho.action_table() == [("hold", "hold"), ("pass K2", "pass K2"), ("pass K3", "pass K3")]


def test_mapped_3v2_policy_in_4v3_never_passes_to_keeper_4() -> None:
    past = random_policy(3, 2)
    rho = keepaway_mapping(past.domain, keepaway_domain(4, 3))
    mapped = rho.apply(past)
    assert isinstance(mapped, Policy) and mapped.domain == keepaway_domain(4, 3)
    rng = np.random.default_rng(5)
    states = rng.uniform(0.0, 25.0, (500, 19))
    states[:, -3:] = rng.uniform(0.0, 180.0, (500, 3))
    actions = [mapped(s) for s in states]
    assert set(actions) == {0, 1, 2}  # all three old actions occur, action 3 (pass K4) never
    assert all(a == past(rho.map_state(s)) for a, s in zip(actions, states))


@pytest.mark.parametrize("old,new", [((3, 2), (5, 4)), ((4, 3), (5, 4)), ((3, 2), (4, 3)), ((3, 2), (3, 2)),
                                     ((3, 2), (4, 2))])
def test_smaller_tasks_map_onto_larger(old: tuple[int, int], new: tuple[int, int]) -> None:
    past = random_policy(*old)
    rho = keepaway_mapping(past.domain, keepaway_domain(*new))
    x, by_name = named_state(rho.target.state_names)
    np.testing.assert_array_equal(rho.map_state(x), [by_name[n] for n in past.domain.state_names])
    np.testing.assert_array_equal(rho.state_map, keepaway_state_indices(*old, *new))
    mapped = rho.apply(past)
    assert mapped(x) in range(old[0])


@pytest.mark.parametrize("old,new", [((4, 3), (3, 2)), ((5, 4), (4, 3)), ((3, 3), (4, 2)), ((4, 2), (3, 3))])
def test_incompatible_tasks_raise(old: tuple[int, int], new: tuple[int, int]) -> None:
    with pytest.raises(ValueError, match="cannot map 'keepaway .* the target has no state variable named"):
        keepaway_mapping(keepaway_domain(*old), keepaway_domain(*new))
    with pytest.raises(ValueError):
        keepaway_state_indices(*old, *new)


def test_mismatched_actions_raise() -> None:
    odd = Domain("keepaway 3v2 odd", 3, ("pass K2", "hold", "pass K3"), state_names=state_variable_names(3, 2))
    with pytest.raises(ValueError, match="are not the first new actions"):
        keepaway_mapping(odd, keepaway_domain(4, 3))


def test_apply_refuses_a_policy_of_another_domain() -> None:
    rho = keepaway_mapping(keepaway_domain(3, 2), keepaway_domain(5, 4))
    with pytest.raises(ValueError, match="policy's domain must be the mapping's source 'keepaway 3v2 25x25', "
                                         "got keepaway 4v3 25x25"):
        rho.apply(random_policy(4, 3))


def test_state_vector_of_the_wrong_task_raises() -> None:
    rho = keepaway_mapping(keepaway_domain(3, 2), keepaway_domain(4, 3))
    with pytest.raises(ValueError, match="vector of 19 variables"):
        rho.map_state(np.zeros(13))


# --------------------------------------------------------------------------- not only Keepaway


class TablePolicy:
    """A tabular policy: action = table[state]."""

    def __init__(self, domain: Domain, table: np.ndarray) -> None:
        self.domain = domain
        self.table = table

    def __call__(self, state: int) -> int:
        return int(self.table[state])


def test_grid_mapping_onto_an_old_grid() -> None:
    """A 4 x 6 grid reuses a 3 x 4 grid's policy; the new map is the old one shifted by (-1, -1)."""
    old = Domain("grid 4x3", 4, ("N", "E", "S", "W"), n_states=12)
    new = Domain("grid 6x4", 4, ("N", "E", "S", "W"), n_states=24)
    cells = shifted_grid_cells((4, 6), (3, 4), offset=(-1, -1))
    assert cells[1 * 6 + 1] == 0  # new (1, 1) is old (0, 0)
    assert cells[2 * 6 + 3] == 1 * 4 + 2  # new (2, 3) is old (1, 2)
    assert cells[0] == 0 and cells[23] == 11  # outside the old map: the nearest old cell
    past = TablePolicy(old, np.arange(12) % 4)
    mapped = grid_mapping(old, new, cells).apply(past)
    assert isinstance(mapped, MappedPolicy) and mapped.domain == new
    assert [mapped(s) for s in range(24)] == [int(cells[s]) % 4 for s in range(24)]


def test_grid_mapping_with_callables_and_an_action_map() -> None:
    """A mirrored grid: rho_S flips columns, rho_A swaps E and W."""
    old = Domain("grid", 4, ("N", "E", "S", "W"), n_states=6)
    new = Domain("grid mirrored", 4, ("N", "E", "S", "W"), n_states=6)
    flip = lambda s: (s // 3) * 3 + (2 - s % 3)  # noqa: E731
    rho = grid_mapping(old, new, flip, [0, 3, 2, 1])
    mapped = rho.apply(TablePolicy(old, np.array([1, 1, 0, 3, 2, 1])))
    assert [mapped(s) for s in range(6)] == [0, 3, 3, 3, 2, 1]
    assert rho.action_table()[1] == ("E", "W")


def test_index_arrays_are_validated() -> None:
    old = Domain("grid a", 2, n_states=3)
    new = Domain("grid b", 3, n_states=4)
    with pytest.raises(ValueError, match=r"state_map must have 4 entries"):
        Mapping(old, new, [0, 1, 2])
    with pytest.raises(ValueError, match=r"state_map entries must be in \[0, 2\], got 0..3"):
        Mapping(old, new, [0, 1, 2, 3])
    with pytest.raises(ValueError, match=r"action_map entries must be in \[0, 2\]"):
        Mapping(old, new, [0, 1, 2, 2], [0, 5])
    with pytest.raises(ValueError, match="identity action map needs"):
        Mapping(new, old, [0, 1, 2])
    with pytest.raises(ValueError, match="needs tabular domains"):
        grid_mapping(keepaway_domain(3, 2), new, [0])
    rho = Mapping(old, new, [0, 1, 2, 2])
    with pytest.raises(ValueError):
        rho.state_map[0] = 1  # stored read-only


def test_mapped_policy_is_accepted_by_pi_reuse() -> None:
    reuse = pytest.importorskip("keepaway_lite.reuse")
    past = random_policy(3, 2)
    new = keepaway_domain(4, 3)
    with pytest.raises(ValueError):
        reuse.PiReuse(past, domain=new)  # unmapped: refused
    strategy = reuse.PiReuse(keepaway_mapping(past.domain, new).apply(past), domain=new)
    action, source = strategy.choose(np.full(19, 5.0), np.zeros(4), 1, np.random.default_rng(0))
    assert source == "past" and action in (0, 1, 2)


def test_navigation_policy_reused_on_a_padded_map() -> None:
    """The navigation map with a wall border added: a policy of the old map runs, cell for cell."""
    gridworld = pytest.importorskip("keepaway_lite.gridworld")
    learners = pytest.importorskip("keepaway_lite.learners")
    old = gridworld.GridWorld()
    old_rows = gridworld.NAVIGATION_MAP.splitlines()
    border = "#" * (len(old_rows[0]) + 2)
    rows = [border] + ["#" + r + "#" for r in old_rows] + [border]
    new = gridworld.GridWorld("\n".join(rows))
    cells = shifted_grid_cells((new.height, new.width), (old.height, old.width), offset=(-1, -1))
    actions = np.random.default_rng(2).integers(4, size=old.domain.n_states)
    past = learners.TabularPolicy(old.domain, actions)
    mapped = grid_mapping(old.domain, new.domain, cells).apply(past)
    assert mapped.domain == new.domain
    for x, y in [(1, 1), (15, 2), (20, 18)]:
        assert mapped(new.state(x + 1, y + 1)) == past(old.state(x, y))
