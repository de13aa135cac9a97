"""A batched TorchRL environment for :class:`pglab.mdp.lqr.LQR` (continuous states and actions).

x_{t+1} = A x_t + B u_t, reward -(x^T Q x + u^T R u), x_0 ~ N(0, Sigma_0); the
horizon T is part of the task (``terminated`` at T), as for the tabular env.
``state_features`` = [x_i x_j (i <= j), 1] are the features of a quadratic
state-value baseline (the LQR value is quadratic in x).
"""

from __future__ import annotations

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Composite, Unbounded
from torchrl.envs import EnvBase

from pglab.envs.specs import done_spec
from pglab.mdp.lqr import LQR


class LQREnv(EnvBase):
    """Batched LQR simulator; ``observation`` is the state x [*B, n], ``action`` u [*B, m]."""

    STEP_READS = ("observation", "action", "step_count")  # the root keys _step reads

    def __init__(
        self,
        lqr: LQR,
        batch_size: tuple[int, ...] | torch.Size = (),
        dtype=torch.float32,
        seed: int | None = None,
        state_features: bool = True,
    ):
        super().__init__(batch_size=torch.Size(batch_size))
        self.lqr = lqr
        self._A, self._B = lqr.A.to(dtype), lqr.B.to(dtype)
        self._Q, self._R = lqr.Q.to(dtype), lqr.R.to(dtype)
        self._L = torch.linalg.cholesky(lqr.Sigma0).to(dtype)
        self._dtype = dtype
        self.emits_state_features = state_features  # returns alone (finite differences) do without
        self._generator = torch.Generator()
        B = self.batch_size
        self._iu = torch.triu_indices(lqr.n, lqr.n)
        self.observation_spec = Composite(
            observation=Unbounded(shape=(*B, lqr.n), dtype=dtype),
            step_count=Unbounded(shape=(*B, 1), dtype=torch.int64),
            shape=B,
        )
        if state_features:
            self.observation_spec["state_features"] = Unbounded(shape=(*B, self.n_state_features), dtype=dtype)
        self.action_spec = Unbounded(shape=(*B, lqr.m), dtype=dtype)
        self.reward_spec = Unbounded(shape=(*B, 1), dtype=dtype)
        self.done_spec = done_spec(B)
        self._set_seed(seed)

    @property
    def n_state_features(self) -> int:
        return self.lqr.n * (self.lqr.n + 1) // 2 + 1

    def _features(self, x: torch.Tensor) -> torch.Tensor:
        # index_select of the two factors: ~4x faster than indexing the outer product.
        quad = x.index_select(-1, self._iu[0]) * x.index_select(-1, self._iu[1])
        return torch.cat([quad, x.new_ones(*x.shape[:-1], 1)], -1)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        B = self.batch_size
        z = torch.randn(*B, self.lqr.n, generator=self._generator, dtype=self._dtype)
        x = z @ self._L.T
        t = torch.zeros(*B, 1, dtype=torch.int64)
        if tensordict is not None and "_reset" in tensordict and "observation" in tensordict:
            keep = ~tensordict["_reset"].reshape(B)
            x = torch.where(keep[..., None], tensordict["observation"], x)
            t = torch.where(keep[..., None], tensordict["step_count"], t)
        false = torch.zeros(*B, 1, dtype=torch.bool)
        out = {
            "observation": x,
            "step_count": t,
            "done": false,
            "terminated": false.clone(),
            "truncated": false.clone(),
        }
        if self.emits_state_features:
            out["state_features"] = self._features(x)
        return TensorDict(out, batch_size=B)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        x, u, t = tensordict["observation"], tensordict["action"], tensordict["step_count"]
        reward = -(((x @ self._Q) * x).sum(-1) + ((u @ self._R) * u).sum(-1))
        x_next = x @ self._A.T + u @ self._B.T
        t_next = t + 1
        end = t_next >= self.lqr.horizon
        out = {
            "observation": x_next,
            "step_count": t_next,
            "reward": reward.unsqueeze(-1),
            "done": end,
            "terminated": end.clone(),
            "truncated": torch.zeros_like(end),
        }
        if self.emits_state_features:
            out["state_features"] = self._features(x_next)
        return TensorDict(out, batch_size=self.batch_size)

    def _set_seed(self, seed: int | None) -> None:
        self._generator.manual_seed(int(seed) if seed is not None else int(torch.seed() % 2**63))
