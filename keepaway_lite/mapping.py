"""Inter-task mappings rho = <rho_S, rho_A> (paper section 2.4): a past policy made executable in a new domain.

rho_S : S_new -> S_past maps a state of the new (target) domain to one of the
past (source) domain, and rho_A : A_past -> A_new maps the past policy's action
back. The mapped policy is Eq. 1 of the paper,

    hat_Pi_past(s) = rho_A(Pi_past(rho_S(s))),

a policy of the *target* domain, which pi-reuse can then take. :class:`Mapping`
is domain-agnostic: rho_S and rho_A are callables or index arrays.

- Keepaway (section 4.2): :func:`keepaway_mapping` derives rho_S from the
  state-variable names (each old variable reads the new variable of the same
  name; the new task's variables about extra keepers and takers are dropped)
  and rho_A is the identity (old action i is new action i).
- Navigation: :func:`grid_mapping` maps the cells of a new grid onto an old
  grid's cells, e.g. a shifted or enlarged map (:func:`shifted_grid_cells`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence, Union

import numpy as np

from keepaway_lite._validate import check_int
from keepaway_lite.mdp import Domain, Policy

StateMap = Union[Callable[[Any], Any], Sequence[int], np.ndarray]
"""rho_S: a callable ``new_state -> past_state``, or an index array (see :class:`Mapping`)."""
ActionMap = Union[Callable[[int], int], Sequence[int], np.ndarray, None]
"""rho_A: a callable ``past_action -> new_action``, an index array, or None (identity)."""


def _index_array(name: str, values: Any, length: int, bound: int) -> np.ndarray:
    a = np.array(values, dtype=np.intp)
    if a.shape != (length,):
        raise ValueError(f"{name} must have {length} entries, got shape {a.shape}")
    if a.size and (a.min() < 0 or a.max() >= bound):
        raise ValueError(f"{name} entries must be in [0, {bound - 1}], got {a.min()}..{a.max()}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Mapping:
    """rho = <rho_S, rho_A> from a ``source`` (past) domain to a ``target`` (new) domain.

    ``state_map`` (rho_S: target state -> source state) is a callable or an index array:

    - feature domains (``state_names``): ``len(source.state_names)`` indices into the
      target's vector; past variable i is ``new_state[state_map[i]]``;
    - tabular domains (``n_states``): a table of ``target.n_states`` source states;
      the past state of new state s is ``state_map[s]``.

    ``action_map`` (rho_A: source action -> target action) is a callable, an array of
    ``source.n_actions`` target actions, or None for the identity (old action i is
    new action i; needs ``source.n_actions <= target.n_actions``).
    """

    source: Domain
    """The past domain, where the reused policy was learned."""
    target: Domain
    """The new domain, where the mapped policy runs."""
    state_map: StateMap
    """rho_S: S_target -> S_source (stored read-only when an array)."""
    action_map: ActionMap = None
    """rho_A: A_source -> A_target (None: identity)."""
    name: str = ""
    """Label for tables and legends (default: "source -> target")."""
    _state_index: np.ndarray | None = field(init=False, repr=False, default=None)
    _action_index: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        src, tgt = self.source, self.target
        if not self.name:
            object.__setattr__(self, "name", f"{src.name} -> {tgt.name}")
        if not callable(self.state_map):
            if src.state_names and tgt.state_names:
                idx = _index_array("state_map", self.state_map, src.n_state_variables, tgt.n_state_variables)
            elif src.n_states is not None and tgt.n_states is not None:
                idx = _index_array("state_map", self.state_map, tgt.n_states, src.n_states)
            else:
                raise ValueError(
                    f"an index-array state_map needs two feature domains or two tabular domains; "
                    f"got {src.name!r} and {tgt.name!r} (pass a callable instead)"
                )
            object.__setattr__(self, "_state_index", idx)
            object.__setattr__(self, "state_map", idx)
        if self.action_map is None:
            if src.n_actions > tgt.n_actions:
                raise ValueError(
                    f"identity action map needs source.n_actions <= target.n_actions, "
                    f"got {src.n_actions} > {tgt.n_actions}"
                )
            actions = np.arange(src.n_actions)
        elif callable(self.action_map):
            actions = [self.action_map(a) for a in range(src.n_actions)]
        else:
            actions = self.action_map
        object.__setattr__(self, "_action_index", _index_array("action_map", actions, src.n_actions, tgt.n_actions))

    # -- rho_S and rho_A -------------------------------------------------------------
    def map_state(self, state: Any) -> Any:
        """rho_S(state): the past domain's view of a state of the new domain."""
        idx = self._state_index
        if idx is None:
            return self.state_map(state)  # type: ignore[operator]
        if self.source.state_names:
            x = np.asarray(state, dtype=float)
            if x.shape != (self.target.n_state_variables,):
                raise ValueError(
                    f"state must be a vector of {self.target.n_state_variables} variables "
                    f"({self.target.name}), got shape {x.shape}"
                )
            return x[idx]
        return int(idx[int(state)])

    def map_action(self, action: int) -> int:
        """rho_A(action): the new domain's action for an action of the past domain."""
        return int(self._action_index[int(action)])

    def apply(self, policy: Policy) -> "MappedPolicy":
        """hat_Pi = rho_A o Pi o rho_S, a policy of the target domain (paper Eq. 1).

        ``policy.domain`` must be the mapping's source, else ValueError.
        """
        domain = getattr(policy, "domain", None)
        if domain != self.source:
            got = domain.name if isinstance(domain, Domain) else repr(domain)
            raise ValueError(
                f"policy's domain must be the mapping's source {self.source.name!r}, got {got}"
            )
        return MappedPolicy(policy, self)

    # -- views for notebooks ------------------------------------------------------
    def table(self) -> list[tuple[str, str, int]]:
        """rho_S of feature domains as rows (past variable name, new variable name, new index)."""
        if self._state_index is None or not self.source.state_names:
            raise ValueError("table() needs an index-array state map between feature domains")
        return [
            (old, self.target.state_names[j], int(j))
            for old, j in zip(self.source.state_names, self._state_index)
        ]

    def dropped(self) -> tuple[str, ...]:
        """The new domain's variables rho_S does not read (feature domains, index-array map)."""
        if self._state_index is None or not self.source.state_names:
            raise ValueError("dropped() needs an index-array state map between feature domains")
        used = set(int(j) for j in self._state_index)
        return tuple(n for j, n in enumerate(self.target.state_names) if j not in used)

    def action_table(self) -> list[tuple[str, str]]:
        """rho_A as rows (past action name, new action name)."""
        return [
            (self.source.action_names[a], self.target.action_names[int(b)])
            for a, b in enumerate(self._action_index)
        ]


@dataclass(frozen=True, eq=False)
class MappedPolicy:
    """A past policy run through a mapping: ``hat_Pi(s) = rho_A(Pi(rho_S(s)))``; ``domain`` is the target."""

    policy: Policy
    """The past policy (of ``mapping.source``)."""
    mapping: Mapping
    """The mapping rho."""
    domain: Domain = field(init=False)
    """The domain the mapped policy is executable in: ``mapping.target``."""

    def __post_init__(self) -> None:
        if getattr(self.policy, "domain", None) != self.mapping.source:
            raise ValueError(f"policy's domain must be the mapping's source {self.mapping.source.name!r}")
        object.__setattr__(self, "domain", self.mapping.target)

    @property
    def name(self) -> str:
        inner = getattr(self.policy, "name", "") or self.mapping.source.name
        return f"rho({inner})"

    def __call__(self, state: Any) -> int:
        m = self.mapping
        return m.map_action(self.policy(m.map_state(state)))


# --------------------------------------------------------------------------- from names


def state_indices_by_name(source_names: Sequence[str], target_names: Sequence[str]) -> np.ndarray:
    """For each source name, the index of the same name in ``target_names``; ValueError listing any missing."""
    where = {n: j for j, n in enumerate(target_names)}
    if len(where) != len(target_names):
        raise ValueError("target state names must be distinct")
    missing = [n for n in source_names if n not in where]
    if missing:
        raise ValueError(f"the target has no state variable named {', '.join(missing)}")
    return np.array([where[n] for n in source_names], dtype=np.intp)


def names_mapping(source: Domain, target: Domain, action_map: ActionMap = None) -> Mapping:
    """A mapping between feature domains that reads each source variable from the same-named target variable."""
    if not source.state_names or not target.state_names:
        raise ValueError(f"names_mapping needs feature domains, got {source.name!r} and {target.name!r}")
    return Mapping(source, target, state_indices_by_name(source.state_names, target.state_names), action_map)


def keepaway_mapping(source: Domain, target: Domain) -> Mapping:
    """rho from N'vM' Keepaway to NvM (N' <= N, M' <= M), from the variable names (paper section 4.2).

    rho_S: each old variable reads the new variable of the same name (``min_j
    d(K2,Tj)`` over 3 takers in 4v3 plays ``min_j d(K2,Tj)`` over 2 in 3v2); the new
    variables about keepers and takers the old task lacked are dropped. rho_A is
    the identity: hold is hold, pass K_i is pass K_i; the old action names must be
    the first new ones. ValueError when the old task has more keepers or takers.
    """
    try:
        idx = state_indices_by_name(source.state_names, target.state_names)
    except ValueError as exc:
        raise ValueError(
            f"cannot map {source.name!r} onto {target.name!r}: {exc} (a Keepaway mapping goes from a task "
            f"to one with at least as many keepers and takers)"
        ) from None
    if tuple(target.action_names[: source.n_actions]) != tuple(source.action_names):
        raise ValueError(
            f"cannot map {source.name!r} onto {target.name!r}: the old actions {list(source.action_names)} "
            f"are not the first new actions {list(target.action_names)}"
        )
    return Mapping(source, target, idx, None)


def keepaway_state_indices(n_keepers_old: int, n_takers_old: int, n_keepers: int, n_takers: int) -> np.ndarray:
    """rho_S of N'vM' -> NvM as indices into the new state vector, from the names alone."""
    from keepaway_lite.keepaway.features import state_variable_names

    check_int("n_keepers_old", n_keepers_old, 2)
    check_int("n_takers_old", n_takers_old, 1)
    check_int("n_keepers", n_keepers, n_keepers_old)
    check_int("n_takers", n_takers, n_takers_old)
    return state_indices_by_name(
        state_variable_names(n_keepers_old, n_takers_old), state_variable_names(n_keepers, n_takers)
    )


# --------------------------------------------------------------------------- grids


def shifted_grid_cells(
    new_shape: tuple[int, int], old_shape: tuple[int, int], offset: tuple[int, int] = (0, 0)
) -> np.ndarray:
    """rho_S between grids as a table: new cell -> old cell, cells numbered ``row * n_cols + col``.

    Shapes are ``(n_rows, n_cols)``. New cell (row, col) is old cell
    (row + offset[0], col + offset[1]), clipped onto the old grid (a new cell beyond
    the old map borrows the nearest old cell).
    """
    nr, nc = (check_int("new rows", new_shape[0], 1), check_int("new cols", new_shape[1], 1))
    orows, ocols = (check_int("old rows", old_shape[0], 1), check_int("old cols", old_shape[1], 1))
    rows, cols = np.divmod(np.arange(nr * nc), nc)
    r = np.clip(rows + int(offset[0]), 0, orows - 1)
    c = np.clip(cols + int(offset[1]), 0, ocols - 1)
    return (r * ocols + c).astype(np.intp)


def grid_mapping(
    source: Domain, target: Domain, cell_map: StateMap, action_map: ActionMap = None
) -> Mapping:
    """rho between two tabular (grid) domains: ``cell_map`` sends each new cell to an old cell.

    ``cell_map`` is a callable ``new_cell -> old_cell`` or a table of ``target.n_states``
    old cells (e.g. :func:`shifted_grid_cells`); ``action_map`` defaults to the identity.
    """
    if source.n_states is None or target.n_states is None:
        raise ValueError(f"grid_mapping needs tabular domains, got {source.name!r} and {target.name!r}")
    return Mapping(source, target, cell_map, action_map)
