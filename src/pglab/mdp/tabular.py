"""The tabular MDP: one definition shared by the simulator and the exact solver.

A :class:`TabularMDP` holds the dynamics P[s, a, s'], the rewards r[s, a, s'],
the start distribution rho0[s], a terminal mask, a discount gamma and an
optional horizon T, and the observation encoding phi[s, a, :] that the policy
sees (lecture §9.2: mu(s, a) = phi(s, a)^T theta).  Two states with the same
phi rows are *aliased*: neither the policy nor a critic reading observations
can tell them apart (lecture §9.1).

Shapes (S states, A actions, d features):

=========  ==============  =================================================
name       shape           meaning
=========  ==============  =================================================
P          [S, A, S]       transition probabilities, rows sum to 1
r          [S, A, S]       reward of the transition (s, a, s')
rho0       [S]             start distribution
terminal   [S] bool        absorbing states: episode ends on entering them
phi        [S, A, d]       observation encoding of each (state, action)
gamma      float           discount, 0 < gamma <= 1
horizon    int or None     at most T steps; None = until termination
=========  ==============  =================================================

J(theta) = E[sum_{t<T} gamma^t r_t]; with ``horizon=None`` the sum runs until
termination (needs gamma < 1 or a policy that terminates almost surely).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class TabularMDP:
    """A finite MDP with an observation encoding; see the module docstring."""

    P: torch.Tensor
    r: torch.Tensor
    rho0: torch.Tensor
    terminal: torch.Tensor
    phi: torch.Tensor
    gamma: float = 1.0
    horizon: int | None = None
    name: str = "mdp"
    state_names: tuple[str, ...] | None = None
    action_names: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        P, r, rho0, terminal, phi = self.P, self.r, self.rho0, self.terminal, self.phi
        if P.ndim != 3 or P.shape[0] != P.shape[2]:
            raise ValueError(f"{self.name}: P must have shape [S, A, S], got {tuple(P.shape)}")
        S, A, _ = P.shape
        if r.shape == (S, A):
            object.__setattr__(self, "r", r[:, :, None].expand(S, A, S).clone())
        elif r.shape != (S, A, S):
            raise ValueError(f"{self.name}: r must have shape [S, A] or [S, A, S], got {tuple(r.shape)}")
        if rho0.shape != (S,):
            raise ValueError(f"{self.name}: rho0 must have shape [{S}], got {tuple(rho0.shape)}")
        if terminal.shape != (S,):
            raise ValueError(f"{self.name}: terminal must have shape [{S}], got {tuple(terminal.shape)}")
        if phi.ndim != 3 or phi.shape[:2] != (S, A):
            raise ValueError(f"{self.name}: phi must have shape [S={S}, A={A}, d], got {tuple(phi.shape)}")
        if (P < 0).any() or not torch.allclose(P.sum(-1), torch.ones(S, A, dtype=P.dtype), atol=1e-9):
            raise ValueError(f"{self.name}: every row P[s, a, :] must be a probability distribution")
        if (rho0 < 0).any() or abs(float(rho0.sum()) - 1.0) > 1e-9:
            raise ValueError(f"{self.name}: rho0 must be a probability distribution")
        if bool((rho0[terminal.to(torch.bool)] > 0).any()):
            raise ValueError(f"{self.name}: rho0 puts mass on a terminal state; episodes must start alive")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"{self.name}: gamma must be in (0, 1], got {self.gamma}")
        if self.horizon is not None and self.horizon < 1:
            raise ValueError(f"{self.name}: horizon must be >= 1 or None, got {self.horizon}")
        if self.horizon is None and self.gamma == 1.0 and not bool(terminal.any()):
            raise ValueError(f"{self.name}: an undiscounted MDP without horizon needs terminal states")
        object.__setattr__(self, "terminal", terminal.to(torch.bool))

    @property
    def n_states(self) -> int:
        return self.P.shape[0]

    @property
    def n_actions(self) -> int:
        return self.P.shape[1]

    @property
    def n_features(self) -> int:
        return self.phi.shape[2]

    @property
    def R(self) -> torch.Tensor:
        """Expected reward R[s, a] = sum_s' P[s, a, s'] r[s, a, s']."""
        return (self.P * self.r).sum(-1)

    def with_horizon(self, horizon: int | None) -> TabularMDP:
        """The same MDP cut after ``horizon`` steps (what a sampler with a time limit sees)."""
        return dataclasses.replace(self, horizon=horizon)

    def to(self, dtype: torch.dtype) -> TabularMDP:
        """A copy whose tensors have ``dtype`` (the exact solver runs in float64)."""
        return dataclasses.replace(
            self,
            P=self.P.to(dtype),
            r=self.r.to(dtype),
            rho0=self.rho0.to(dtype),
            phi=self.phi.to(dtype),
        )

    def aliased_groups(self) -> list[list[int]]:
        """Groups of non-terminal states whose encodings phi[s] are identical."""
        groups: dict[bytes, list[int]] = {}
        for s in range(self.n_states):
            if not bool(self.terminal[s]):
                groups.setdefault(self.phi[s].numpy().tobytes(), []).append(s)
        return [g for g in groups.values() if len(g) > 1]
