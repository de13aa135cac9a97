"""A batched self-play Go environment for TorchRL over many raw pyspiel states.

TorchRL's OpenSpielWrapper wraps one state (≈ 1,100 moves/s here against
≈ 395,000 for raw pyspiel), so this EnvBase steps B states per call instead.
Both colors are played by the same policy (self-play, as for p_rho in
Silver et al. 2016); observations are from the view of the player to move.

TensorDict keys (batch B, P = N*N):
    board        int8 (B, N, N)   +1 = stones of the player to move, -1 = the opponent's
    to_play      int8 (B, 1)      the absolute color to move (BLACK = 1, WHITE = -1)
    action_mask  bool (B, P + 1)  legal actions (pass last)
    action       int64 (B,)       an action index
    reward       float (B, 1)     z for the player who just moved: +1 win, -1 loss, 0 until the end
    done / terminated / truncated  bool (B, 1)
An illegal action raises ValueError naming the env index.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from pglab.go.rules.board import board_from_state, color_of_player, make_game


class GoSelfPlayEnv(EnvBase):
    """B independent Go games stepped together (OpenSpiel rules, Tromp-Taylor result)."""

    def __init__(self, num_envs: int = 16, board_size: int = 9, komi: float = 7.5):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        super().__init__(batch_size=torch.Size([num_envs]))
        self.game = make_game(board_size, komi)
        self.board_size = board_size
        self.num_actions = board_size * board_size + 1
        self.states = [self.game.new_initial_state() for _ in range(num_envs)]
        b, n, a = num_envs, board_size, self.num_actions
        self.observation_spec = Composite(
            board=Bounded(low=-1, high=1, shape=(b, n, n), dtype=torch.int8),
            to_play=Bounded(low=-1, high=1, shape=(b, 1), dtype=torch.int8),
            action_mask=Binary(n=a, shape=(b, a), dtype=torch.bool),
            shape=(b,),
        )
        self.action_spec = Categorical(n=a, shape=(b,), dtype=torch.int64)
        self.reward_spec = Unbounded(shape=(b, 1), dtype=torch.float32)
        self.done_spec = Composite(
            done=Binary(n=1, shape=(b, 1), dtype=torch.bool),
            terminated=Binary(n=1, shape=(b, 1), dtype=torch.bool),
            truncated=Binary(n=1, shape=(b, 1), dtype=torch.bool),
            shape=(b,),
        )

    def _observe(self) -> dict:
        b, n = len(self.states), self.board_size
        board = np.zeros((b, n, n), dtype=np.int8)
        to_play = np.zeros((b, 1), dtype=np.int8)
        mask = np.zeros((b, self.num_actions), dtype=bool)
        for i, s in enumerate(self.states):
            if s.is_terminal():
                board[i] = board_from_state(s, n)
                continue
            color = color_of_player(s.current_player())
            board[i] = board_from_state(s, n) * color
            to_play[i, 0] = color
            mask[i] = s.legal_actions_mask()
        mask_t = torch.from_numpy(mask)
        # random actions from the spec (check_env_specs, rand_step) stay legal; finished
        # games keep a dummy pass that _step ignores
        spec_mask = mask_t.clone()
        spec_mask[~spec_mask.any(1), -1] = True
        self.action_spec.update_mask(spec_mask)
        return {"board": torch.from_numpy(board), "to_play": torch.from_numpy(to_play), "action_mask": mask_t}

    def _reset(self, tensordict: TensorDict | None = None, **kwargs) -> TensorDict:
        which = None
        if tensordict is not None and "_reset" in tensordict:
            which = tensordict["_reset"].reshape(-1).tolist()
        for i in range(len(self.states)):
            if which is None or which[i]:
                self.states[i] = self.game.new_initial_state()
        done = torch.tensor([[state.is_terminal()] for state in self.states])
        return TensorDict(
            {**self._observe(), "done": done, "terminated": done.clone(), "truncated": torch.zeros_like(done)},
            batch_size=self.batch_size,
        )

    def _step(self, tensordict: TensorDict) -> TensorDict:
        actions = tensordict["action"].reshape(-1).tolist()
        reward = np.zeros((len(self.states), 1), dtype=np.float32)
        for i, (s, a) in enumerate(zip(self.states, actions)):
            if s.is_terminal():
                continue
            mover = s.current_player()
            if a not in s.legal_actions():
                raise ValueError(f"env {i}: action {a} is illegal")
            s.apply_action(int(a))
            if s.is_terminal():
                reward[i, 0] = float(np.sign(s.returns()[mover]))
        done = torch.tensor([[state.is_terminal()] for state in self.states])
        return TensorDict(
            {
                **self._observe(),
                "reward": torch.from_numpy(reward),
                "done": done,
                "terminated": done.clone(),
                "truncated": torch.zeros_like(done),
            },
            batch_size=self.batch_size,
        )

    def _set_seed(self, seed: int | None) -> None:
        """The rules are deterministic: the seed only matters to the policy."""
