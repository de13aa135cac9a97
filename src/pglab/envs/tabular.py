"""A batched TorchRL environment simulating any :class:`~pglab.mdp.TabularMDP`.

The agent observes only the encoding phi(s, ., .) of its state (``observation``,
shape [*B, A, d]), so aliased states are truly indistinguishable to the policy
and to critics that read observations.  ``state_features`` x(s) = [mean_a
phi(s, a), 1] is the same encoding reduced for state-value critics (computed
once per state here rather than per step in the critic: it is a function of
the observation, so aliasing stays real).  The state index (``state``) and the
step counter (``step_count``, t of s_t) are in the tensordict for diagnostics and
for gamma^t weights, never for the policy.

The horizon T of the MDP is part of the task (J sums T steps), so reaching it
sets ``terminated`` as well as ``truncated``: value estimators must not
bootstrap past T, otherwise truncation would masquerade as bias against the
exact solver, which uses the same T.

``absorbing=True`` (what the estimators use): reaching a terminal state does
not signal ``done``; the env stays there with reward 0 until the horizon, and
``absorbed`` marks those steps.  Every env of the batch is then done exactly at
T, so a Collector never makes a partial reset mid-batch (the costly part of its
loop, measured in benchmarks/gradient_throughput.py); the sampler masks the
absorbed steps instead.  The episodes and their returns are the same.
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from pglab.envs.specs import done_spec
from pglab.mdp.tabular import TabularMDP


def state_feature_table(phi: torch.Tensor) -> torch.Tensor:
    """x(s) = [mean_a phi(s, a), 1] for every state: [S, d + 1]."""
    return torch.cat([phi.mean(1), torch.ones(phi.shape[0], 1, dtype=phi.dtype)], dim=-1)


class TabularEnv(EnvBase):
    """Batched simulator of a tabular MDP.

    ``STEP_READS``: the root keys ``_step`` reads (never the observation).

    Args:
        mdp: the MDP; its ``horizon`` caps episodes (None: until termination).
        batch_size: shape of the env batch, e.g. (K, N) for K repetitions of N episodes.
        dtype: dtype of observations and rewards.
        seed: seed of the env's own generator (dynamics and start states).
        absorbing: hold finished episodes in their terminal state until the horizon
            instead of signalling done (needs a finite horizon).
        state_features: emit x(s) (``state_features``) for state-value critics;
            returns alone (finite differences) do without.
    """

    STEP_READS = ("state", "action", "step_count")

    def __init__(
        self,
        mdp: TabularMDP,
        batch_size: tuple[int, ...] | torch.Size = (),
        dtype: torch.dtype = torch.float32,
        seed: int | None = None,
        absorbing: bool = False,
        state_features: bool = True,
    ):
        super().__init__(batch_size=torch.Size(batch_size))
        if absorbing and mdp.horizon is None:
            raise ValueError(f"{mdp.name}: absorbing=True needs a finite horizon")
        self.mdp = mdp
        self.absorbing = absorbing
        self.emits_state_features = state_features
        S, A, n_features = mdp.n_states, mdp.n_actions, mdp.n_features
        # Tables flattened to 2-D so that every per-step lookup is one index_select
        # (5-6x faster than advanced indexing phi[s], cdf[s, a] on [K, N] batches).
        self._phi = mdp.phi.to(dtype).reshape(S, A * n_features)
        self._x = state_feature_table(mdp.phi).to(dtype)
        cdf = mdp.P.cumsum(-1).to(torch.float64)
        cdf[..., -1] = 1.0  # guard against rounding: every uniform lands somewhere
        self._cdf = cdf.reshape(S * A, S)  # row s * A + a
        self._r = mdp.r.to(dtype).reshape(-1)  # entry (s * A + a) * S + s2
        self._rho0_cdf = mdp.rho0.cumsum(-1).to(torch.float64)
        self._rho0_cdf[-1] = 1.0
        self._terminal = mdp.terminal
        self._horizon = mdp.horizon
        self._generator = torch.Generator()
        B = self.batch_size
        self.observation_spec = Composite(
            observation=Unbounded(shape=(*B, A, n_features), dtype=dtype),
            state=Categorical(S, shape=B, dtype=torch.int64),
            step_count=Unbounded(shape=(*B, 1), dtype=torch.int64),
            absorbed=Categorical(2, shape=(*B, 1), dtype=torch.bool),
            shape=B,
        )
        if state_features:
            self.observation_spec["state_features"] = Unbounded(shape=(*B, n_features + 1), dtype=dtype)
        self.action_spec = Categorical(A, shape=B, dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(*B, 1), dtype=dtype)
        self.done_spec = done_spec(B)
        self._set_seed(seed)

    def _sample(self, cdf: torch.Tensor) -> torch.Tensor:
        u = torch.rand(cdf.shape[:-1] + (1,), generator=self._generator, dtype=torch.float64)
        return torch.searchsorted(cdf, u).squeeze(-1).clamp_max(cdf.shape[-1] - 1)

    def _observe(self, s: torch.Tensor, t: torch.Tensor) -> dict[str, torch.Tensor]:
        flat = s.reshape(-1)
        out = {
            "observation": self._phi.index_select(0, flat).view(*s.shape, self.mdp.n_actions, self.mdp.n_features),
            "state": s,
            "step_count": t,
            "absorbed": self._terminal[s].unsqueeze(-1) if self.absorbing else torch.zeros_like(t, dtype=torch.bool),
        }
        if self.emits_state_features:
            out["state_features"] = self._x.index_select(0, flat).view(*s.shape, -1)
        return out

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.batch_size
        s = self._sample(self._rho0_cdf.expand(*B, -1).contiguous())
        t = torch.zeros(*B, 1, dtype=torch.int64)
        if tensordict is not None and "_reset" in tensordict:
            # Partial reset: keep the envs that are not being reset as they are.
            keep = ~tensordict["_reset"].reshape(B)
            if "state" in tensordict:
                s = torch.where(keep, tensordict["state"], s)
                t = torch.where(keep[..., None], tensordict["step_count"], t)
        out = self._observe(s, t)
        false = torch.zeros(*B, 1, dtype=torch.bool)
        out.update(done=false, terminated=false.clone(), truncated=false.clone())
        return TensorDict(out, batch_size=B)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        s, a, t = tensordict["state"], tensordict["action"], tensordict["step_count"]
        state_action = s * self.mdp.n_actions + a
        next_s = self._sample(self._cdf.index_select(0, state_action.reshape(-1)).view(*s.shape, -1))
        r = self._r.take(state_action * self.mdp.n_states + next_s).unsqueeze(-1)
        t_next = t + 1
        if self.absorbing:
            # A finished episode stays in its terminal state and earns nothing until T.
            done_before = self._terminal[s]
            next_s = torch.where(done_before, s, next_s)
            r = r.masked_fill(done_before.unsqueeze(-1), 0.0)
            at_goal = torch.zeros_like(t_next, dtype=torch.bool)
        else:
            at_goal = self._terminal[next_s].unsqueeze(-1)
        at_horizon = (t_next >= self._horizon) if self._horizon is not None else torch.zeros_like(at_goal)
        out = self._observe(next_s, t_next)
        out.update(
            reward=r,
            done=at_goal | at_horizon,
            terminated=at_goal | at_horizon,
            truncated=at_horizon & ~at_goal,
        )
        return TensorDict(out, batch_size=self.batch_size)

    def _set_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(int(seed) if seed is not None else int(torch.seed() % 2**63))
