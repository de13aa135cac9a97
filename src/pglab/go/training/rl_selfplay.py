"""Batched self-play of B Go games through TorchRL: ``env.rollout`` of ``GoSelfPlayEnv`` with a mixed policy.

AlphaGo's RL and value-data pipelines (Silver et al. 2016, Methods "Reinforcement
learning of policy networks", "Reinforcement learning of value networks") play
many games at once, each move chosen by one of several networks: p_rho against
an opponent p_rho- from the pool, or p_sigma until move U-1, a uniform random
move at U and p_rho afterwards. ``MixedPolicy`` is that policy for TorchRL: a
callable TensorDict -> TensorDict that asks ``assign(td)`` which network moves
in each game (an index into ``nets``; ``RANDOM`` = uniform over sensible moves)
and evaluates every network once per step on its own rows (batched inference).

Why ``env.rollout(break_when_all_done=True)`` and not a ``Collector``: REINFORCE
needs whole games (z is known only at the end) played against one opponent per
iteration, while a Collector cuts a fixed ``frames_per_batch`` and resets a
finished game at once (partial reset), so a batch would mix finished, restarted
and unfinished games. ``rollout`` with ``break_when_all_done`` steps all B games
without resets until the last one ends; ``GoSelfPlayEnv`` ignores the dummy
actions of games already over.

Moves follow ``agents.SLAgent``: legal, never filling one's own eye, pass always
allowed; sampled from softmax(logits) at temperature 1 (AlphaGo samples both
players in self-play).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded

from pglab.go.models.features import eyes_batch, num_planes
from pglab.go.models.features_compiled import encode_batch
from pglab.go.rules.board import BLACK
from pglab.go.training.selfplay_env import GoSelfPlayEnv

RANDOM = -1
"""``assign`` value: a uniform random sensible move (not pass unless nothing else is legal)."""
DONE = -2
"""The ``actor`` recorded for a game that was already over at that step."""


class HistoryGoEnv(GoSelfPlayEnv):
    """``GoSelfPlayEnv`` plus what the feature planes need: the last moves and the move number.

    Extra keys: ``history`` int64 (B, H) the last H actions, most recent first,
    -1 before the game start; ``ply`` int64 (B, 1) moves played so far.
    """

    def __init__(self, num_envs: int = 16, board_size: int = 9, komi: float = 7.5, history: int = 4):
        super().__init__(num_envs, board_size, komi)
        self.history_len = history
        b = num_envs
        self.observation_spec["history"] = Bounded(
            low=-1, high=self.num_actions - 1, shape=(b, history), dtype=torch.int64
        )
        self.observation_spec["ply"] = Bounded(low=0, high=self.game.max_game_length(), shape=(b, 1), dtype=torch.int64)

    @property
    def max_game_length(self) -> int:
        return self.game.max_game_length()

    def _observe(self) -> dict:
        obs = super()._observe()
        hist = np.full((len(self.states), self.history_len), -1, dtype=np.int64)
        ply = np.zeros((len(self.states), 1), dtype=np.int64)
        for i, s in enumerate(self.states):
            game_moves = s.history()
            ply[i, 0] = len(game_moves)
            last = game_moves[::-1][: self.history_len]
            hist[i, : len(last)] = last
        obs["history"] = torch.from_numpy(hist)
        obs["ply"] = torch.from_numpy(ply)
        return obs


def sensible(board: np.ndarray, legal: np.ndarray) -> np.ndarray:
    """Legal moves minus own-eye fills, pass always allowed (``agents.legal_mask`` + SLAgent's pass).

    ``board`` is from the mover's view (+1 = own stones), as the env gives it.
    """
    mask = legal.copy()
    p = mask.shape[1] - 1
    mask[:, :p] &= ~eyes_batch(board, BLACK)
    mask[:, p] = True
    return mask


def planes_of(board: np.ndarray, history: np.ndarray, legal: np.ndarray, bins: int) -> np.ndarray:
    """The SL net's input planes (``features.encode_batch``, compiled: ``features_compiled``) of mover-view boards.

    A mover-view board with ``to_play = BLACK`` gives the same planes as the
    absolute board with the true color (every plane is relative to the mover).
    """
    return encode_batch(board, BLACK, history, legal, bins)


class MixedPolicy:
    """One move in each of B games, each chosen by the network ``assign(td)[i]`` (or at random).

    Writes ``planes`` uint8 (B, C, N, N), ``mask`` bool (B, A) (the sensible
    moves), ``action`` int64 (B,) and ``actor`` int64 (B,) (the index used;
    ``DONE`` for finished games) into the tensordict.
    """

    def __init__(
        self,
        env: HistoryGoEnv,
        nets: Sequence[torch.nn.Module],
        assign: Callable[[TensorDictBase], torch.Tensor],
        generator: torch.Generator,
        bins: int = 4,
    ):
        self.env, self.nets, self.assign, self.generator, self.bins = env, list(nets), assign, generator, bins

    def __call__(self, td: TensorDictBase) -> TensorDictBase:
        legal = td["action_mask"].numpy()
        b, a = legal.shape
        n = td["board"].shape[-1]
        # rollout(break_when_all_done) hands a finished game its last live observation again,
        # so "over" is read from the env's states, not from the tensordict
        active = np.array([not game_state.is_terminal() for game_state in self.env.states]) & legal.any(1)
        who = self.assign(td).clone()
        who[torch.from_numpy(~active)] = DONE
        planes = np.zeros((b, num_planes(self.bins), n, n), dtype=np.uint8)
        mask = np.zeros((b, a), dtype=bool)
        mask[:, a - 1] = True
        rows = np.flatnonzero(active)
        if rows.size:
            board = td["board"].numpy()[rows]
            planes[rows] = planes_of(board, td["history"].numpy()[rows], legal[rows], self.bins)
            mask[rows] = sensible(board, legal[rows])
        planes_t, mask_t = torch.from_numpy(planes), torch.from_numpy(mask)
        logits = torch.zeros(b, a)
        with torch.inference_mode():
            for k, net in enumerate(self.nets):
                sel = (who == k).nonzero().squeeze(1)
                if sel.numel():
                    logits[sel] = net(planes_t[sel].float())
        rand = who == RANDOM
        # a uniform random move is not a pass unless nothing else is sensible
        rand_mask = mask_t.clone()
        rand_mask[:, -1] = ~mask_t[:, :-1].any(1)
        logits = torch.where(rand.unsqueeze(1), torch.zeros_like(logits), logits)
        use = torch.where(rand.unsqueeze(1), rand_mask, mask_t)
        prob = torch.softmax(logits.masked_fill(~use, float("-inf")), dim=1)
        action = torch.multinomial(prob, 1, generator=self.generator).squeeze(1)
        action[who == DONE] = a - 1
        td.set("planes", planes_t)
        td.set("mask", mask_t)
        td.set("action", action)
        td.set("actor", who)
        return td


def play(env: HistoryGoEnv, policy: MixedPolicy) -> TensorDict:
    """B complete games from the empty board: a (B, T) tensordict, T = the longest game + 1."""
    return env.rollout(env.max_game_length + 1, policy, break_when_all_done=True, auto_reset=True)


def live_steps(td: TensorDictBase) -> torch.Tensor:
    """bool (B, T): a move of the game was played at step t (the game had not ended before)."""
    done = td["next", "done"][..., 0].to(torch.int64)
    return (done.cumsum(1) - done) == 0


def game_results(td: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
    """(winner color (B,), length in moves (B,)) of the games of ``play``; a draw has winner 0.

    The env's terminal reward is z for the player who made the last move.
    """
    length = live_steps(td).sum(1)
    last = (length - 1).clamp(min=0)
    idx = torch.arange(td.shape[0])
    reward = td["next", "reward"][idx, last, 0]
    mover = td["to_play"][idx, last, 0].float()
    return (mover * torch.sign(reward)).to(torch.int64), length


def outcome_for_mover(td: TensorDictBase, winner: torch.Tensor) -> torch.Tensor:
    """z_t (B, T) in {-1, 0, +1}: the final outcome from the view of the player to move at step t."""
    return (td["to_play"][..., 0].to(torch.int64) * winner.unsqueeze(1)).float()
