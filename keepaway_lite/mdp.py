"""Extended MDPs (paper section 2.1): domains <S, A, T>, tasks <D, R>, policies, the gain W.

A *domain* fixes the state space, the action space and the transition function;
a *task* adds a reward function. Tasks of one domain differ only in reward, so a
policy learned for one task can be executed, and reused, in another task of the
same domain. Reusing it in another domain needs a mapping (:mod:`keepaway_lite.mapping`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from keepaway_lite._validate import check_int


@dataclass(frozen=True)
class Domain:
    """A domain D = <S, A, T>: what a policy needs to be executable in it.

    Two domains are the same when their names, actions and state spaces are equal;
    a policy carries its domain so that pi-reuse can refuse a policy of another
    domain that has not been mapped.
    """

    name: str
    """Human-readable identifier, e.g. ``"navigation 24x21"`` or ``"keepaway 3v2 25x25"``."""
    n_actions: int
    """Number of discrete actions, numbered 0 .. n_actions - 1."""
    action_names: tuple[str, ...] = ()
    """One name per action (empty: ``"a0"``, ``"a1"``, ...)."""
    n_states: int | None = None
    """Number of discrete states (tabular domains), else None."""
    state_names: tuple[str, ...] = ()
    """Names of the continuous state variables (feature domains), else empty."""

    def __post_init__(self) -> None:
        check_int("n_actions", self.n_actions, 1)
        if self.n_states is not None:
            check_int("n_states", self.n_states, 1)
        if not self.action_names:
            object.__setattr__(self, "action_names", tuple(f"a{i}" for i in range(self.n_actions)))
        object.__setattr__(self, "action_names", tuple(self.action_names))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        if len(self.action_names) != self.n_actions:
            raise ValueError(
                f"action_names must have n_actions = {self.n_actions} entries, "
                f"got {len(self.action_names)}"
            )

    @property
    def n_state_variables(self) -> int:
        """Length of a state vector (0 for tabular domains)."""
        return len(self.state_names)
