"""AlphaGo's RL policy network p_rho: REINFORCE by self-play against a pool (Silver et al. 2016).

p_rho has the architecture of p_sigma and starts at rho = sigma. Iteration i
plays ``games`` games at once (``selfplay.play``), p_rho as Black in the first
half and as White in the second, against one opponent p_rho- drawn uniformly
from the ``OpponentPool``; then one gradient step of REINFORCE (lecture: the
likelihood-ratio policy gradient, Williams 1992; AlphaGo's Eq. 2 without the
baseline):

    Delta rho  ∝  sum_i sum_t  z_t^i  grad_rho log p_rho(a_t^i | s_t^i)

over p_rho's own moves t only, with the terminal reward z_t = +1 for a win and
-1 for a loss from the view of p_rho (the player to move at t). The loss is
TorchRL's ``ReinforceLoss`` with a frozen all-zero critic and ``advantage = z``
(so the "return" is exactly z); it averages over the moves of the batch,
i.e. AlphaGo's (1/n) sum_i sum_t up to the constant mean game length.
Every ``snapshot_every`` iterations (AlphaGo: 500) the current rho joins the pool.

Randomness is drawn from generators seeded by (seed, iteration, purpose), so
an iteration replays identically after a resume; ``state_dict`` holds rho,
the optimizer, the pool, the iteration and the history.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.modules import MaskedCategorical, ProbabilisticActor, ValueOperator
from torchrl.objectives import ReinforceLoss

from .board import BLACK, WHITE
from .match import wilson_interval
from .pool import OpponentPool
from .selfplay import HistoryGoEnv, MixedPolicy, game_results, live_steps, outcome_for_mover, play

OPTIMIZERS = ("sgd", "adam")


@dataclass
class RLConfig:
    """REINFORCE settings (AlphaGo: n = 128 games, 10,000 iterations, SGD lr 0.001, snapshot every 500)."""

    iterations: int = 10
    """REINFORCE iterations (AlphaGo: 10,000)"""
    games: int = 32
    """n, games per iteration, even: p_rho is Black in half of them (AlphaGo: 128)"""
    lr: float = 1e-4
    """step size of the optimizer"""
    optimizer: str = "adam"
    """'adam' or 'sgd' (AlphaGo: SGD, 0.001)"""
    snapshot_every: int = 2
    """k: rho joins the opponent pool every k iterations (AlphaGo: 500)"""
    eval_every: int = 2
    """win rate vs p_sigma every this many iterations (and at 0 and at the end)"""
    eval_games: int = 64
    """fresh games per evaluation, even"""
    bins: int = 4
    """``bins`` of the feature planes (p_sigma's)"""
    seed: int = 0

    def __post_init__(self):
        for name in ("iterations", "games", "snapshot_every", "eval_every", "eval_games", "bins"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("games", "eval_games"):
            if getattr(self, name) % 2:
                raise ValueError(f"{name} must be even (half the games with each color), got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be positive, got {self.lr}")
        if self.optimizer not in OPTIMIZERS:
            raise ValueError(f"optimizer must be one of {', '.join(OPTIMIZERS)}, got {self.optimizer!r}")


def _seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0])


PURPOSE_TRAIN, PURPOSE_POOL, PURPOSE_EVAL, PURPOSE_FINAL = 1, 2, 3, 4


class _Planes(nn.Module):
    """uint8 planes -> the policy network's logits."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = net

    def forward(self, planes: torch.Tensor) -> torch.Tensor:
        return self.net(planes.float())


class _ZeroCritic(nn.Module):
    def forward(self, planes: torch.Tensor) -> torch.Tensor:
        return torch.zeros(planes.shape[0], 1)


def reinforce_loss(net: nn.Module) -> ReinforceLoss:
    """TorchRL's ReinforceLoss over p_rho = ``net``: masked categorical over sensible moves, zero critic."""
    module = TensorDictModule(_Planes(net), in_keys=["planes"], out_keys=["logits"])
    actor = ProbabilisticActor(module, in_keys={"logits": "logits", "mask": "mask"}, out_keys=["action"],
                               distribution_class=MaskedCategorical, return_log_prob=False)
    critic = ValueOperator(_ZeroCritic(), in_keys=["planes"])
    return ReinforceLoss(actor, critic, functional=False)


def color_split(games: int) -> torch.Tensor:
    """p_rho's color in each game: Black in the first half, White in the second."""
    return torch.tensor([BLACK] * (games // 2) + [WHITE] * (games - games // 2), dtype=torch.int64)


def play_match(a: nn.Module, b: nn.Module, games: int, board_size: int, komi: float, seed: int,
               bins: int = 4) -> tuple[TensorDict, torch.Tensor, torch.Tensor]:
    """``games`` games of ``a`` against ``b`` (``a`` Black in the first half): (rollout td, a's color, winner)."""
    env = HistoryGoEnv(games, board_size, komi, history=bins)
    color = color_split(games)
    gen = torch.Generator().manual_seed(seed)
    policy = MixedPolicy(env, [a, b], lambda td: (td["to_play"][:, 0].to(torch.int64) != color).to(torch.int64),
                         gen, bins)
    td = play(env, policy)
    winner, _ = game_results(td)
    return td, color, winner


def score(color: torch.Tensor, winner: torch.Tensor) -> float:
    """Wins of the player of ``color`` (a draw counts 1/2)."""
    return float(((winner == color).float() + 0.5 * (winner == 0).float()).sum())


def winrate(a: nn.Module, b: nn.Module, games: int, board_size: int, komi: float, seed: int,
            bins: int = 4) -> dict:
    """Win rate of ``a`` vs ``b`` over fresh sampled games, with a Wilson 95% interval."""
    _, color, winner = play_match(a, b, games, board_size, komi, seed, bins)
    wins = score(color, winner)
    lo, hi = wilson_interval(wins, games)
    return {"winrate": wins / games, "ci_low": lo, "ci_high": hi, "games": games, "wins": wins}


def mean_entropy(net: nn.Module, planes: torch.Tensor, mask: torch.Tensor, batch: int = 1024) -> float:
    """Mean entropy (nats) of softmax(logits) over the sensible moves, over the given positions."""
    total = 0.0
    with torch.inference_mode():
        for i in range(0, len(planes), batch):
            logp = torch.log_softmax(net(planes[i:i + batch].float()).masked_fill(~mask[i:i + batch], float("-inf")), 1)
            total += float(-(logp.exp() * logp.nan_to_num(0.0, 0.0, 0.0)).sum())
    return total / max(1, len(planes))


class ReinforceTrainer:
    """p_rho trained by self-play REINFORCE against the pool; ``step()`` runs one iteration."""

    def __init__(self, sl_net: nn.Module, config: RLConfig, board_size: int, komi: float):
        self.cfg, self.board_size, self.komi = config, board_size, komi
        self.sigma = copy.deepcopy(sl_net).eval()
        for p in self.sigma.parameters():
            p.requires_grad_(False)
        self.rho = copy.deepcopy(sl_net)
        self.opponent = copy.deepcopy(self.sigma)
        self.loss = reinforce_loss(self.rho)
        params = list(self.rho.parameters())
        self.optimizer = (torch.optim.Adam(params, lr=config.lr) if config.optimizer == "adam"
                          else torch.optim.SGD(params, lr=config.lr))
        self.pool = OpponentPool()
        self.pool.add(self.rho, 0)   # rho_0 = sigma
        self.iteration = 0
        self.history: list[dict] = []
        self.evals: list[dict] = []

    def step(self) -> dict:
        """One iteration: n games vs a pool opponent, one REINFORCE step, maybe a snapshot."""
        cfg, it = self.cfg, self.iteration
        opp = self.pool.sample(np.random.default_rng(_seed(cfg.seed, it, PURPOSE_POOL)))
        self.pool.load_into(opp, self.opponent)
        self.rho.eval()
        td, color, winner = play_match(self.rho, self.opponent, cfg.games, self.board_size, self.komi,
                                       _seed(cfg.seed, it, PURPOSE_TRAIN), cfg.bins)
        z = outcome_for_mover(td, winner)
        own = live_steps(td) & (td["actor"] == 0)          # p_rho's moves only
        batch = TensorDict({"planes": td["planes"][own], "mask": td["mask"][own], "action": td["action"][own],
                            "advantage": z[own].unsqueeze(-1), "value_target": z[own].unsqueeze(-1)},
                           batch_size=[int(own.sum())])
        self.rho.train()
        self.optimizer.zero_grad()
        loss = self.loss(batch)["loss_actor"]
        loss.backward()
        self.optimizer.step()
        self.rho.eval()
        self.iteration += 1
        if self.iteration % cfg.snapshot_every == 0:
            self.pool.add(self.rho, self.iteration)
        _, length = game_results(td)
        rec = {"iteration": self.iteration, "opponent": self.pool.iterations[opp],
               "train_winrate": score(color, winner) / cfg.games, "loss": float(loss.detach()),
               "moves": int(own.sum()), "mean_length": float(length.float().mean()), "pool_size": len(self.pool)}
        self.history.append(rec)
        return rec

    def evaluate(self) -> dict:
        """Win rate of p_rho vs p_sigma on ``eval_games`` fresh games (seeded by the iteration), kept in ``evals``."""
        rec = {"iteration": self.iteration,
               **winrate(self.rho, self.sigma, self.cfg.eval_games, self.board_size, self.komi,
                         _seed(self.cfg.seed, self.iteration, PURPOSE_EVAL), self.cfg.bins)}
        self.evals.append(rec)
        return rec

    def final_evaluation(self, games: int) -> dict:
        """The headline win rate of the final p_rho vs p_sigma on ``games`` fresh games, and both
        policies' mean entropy on the positions of those games (a win rate bought by collapsing to
        near-deterministic play would show as a much lower entropy of p_rho)."""
        td, color, winner = play_match(self.rho, self.sigma, games, self.board_size, self.komi,
                                       _seed(self.cfg.seed, self.iteration, PURPOSE_FINAL), self.cfg.bins)
        wins = score(color, winner)
        lo, hi = wilson_interval(wins, games)
        live = live_steps(td)
        planes, mask = td["planes"][live], td["mask"][live]
        return {"winrate": wins / games, "ci_low": lo, "ci_high": hi, "games": games, "wins": wins,
                "entropy_rho": mean_entropy(self.rho, planes, mask),
                "entropy_sigma": mean_entropy(self.sigma, planes, mask)}

    def due_for_evaluation(self) -> bool:
        """At iteration 0 (p_rho = p_sigma), every ``eval_every`` iterations and at the end."""
        done = {e["iteration"] for e in self.evals}
        due = self.iteration % self.cfg.eval_every == 0 or self.iteration == self.cfg.iterations
        return due and self.iteration not in done

    def done(self) -> bool:
        return self.iteration >= self.cfg.iterations

    def state_dict(self) -> dict:
        return {"iteration": self.iteration, "rho": self.rho.state_dict(), "optimizer": self.optimizer.state_dict(),
                "pool": self.pool.state_dict(), "history": list(self.history), "evals": list(self.evals)}

    def load_state_dict(self, state: dict) -> None:
        self.rho.load_state_dict(state["rho"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.pool.load_state_dict(state["pool"])
        self.iteration = int(state["iteration"])
        self.history = [dict(r) for r in state["history"]]
        self.evals = [dict(r) for r in state["evals"]]
