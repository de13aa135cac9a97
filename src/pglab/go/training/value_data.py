"""Training data for the value network v_theta (Silver et al. 2016, Methods "Reinforcement learning of value networks").

AlphaGo's scheme, one position per game: draw U ~ unif{1, ..., U_max}; moves
1 .. U-1 are sampled from p_sigma, move U is a uniform random legal move,
moves U+1 .. end are sampled from p_rho; the single training pair is
(s_{U+1}, z_{U+1}), the position after the random move and the final outcome
z = ±1 from the view of **the player to move in s_{U+1}** (Tromp-Taylor area
score with komi, OpenSpiel's result). Successive positions of one game differ
by one stone and share the outcome, so training on all of them lets the
network memorise games (AlphaGo: MSE 0.19 train / 0.37 test on all KGS
positions vs 0.226 / 0.234 on one position per self-play game).

The contrast set keeps *all* positions of fewer games of the same generator,
cut to the same number of positions (the first ones in game order). Both sets are split train/test by game.
A game that ends before move U (both players passed) yields no position and is
counted in ``dropped``.

In plies from 0: plies < U-1 by p_sigma, ply U-1 random, plies >= U by p_rho;
the sample is the observation at ply U (``ply`` key of the env).

Each position keeps the colour to move (``to_play``: the planes are from the
mover's view and do not say it; ``inputs(colour=True)`` appends it as
``features.colour_planes``) and, in the one-per-game set, the moves that led
to it (``moves``: the U actions of plies 0 .. U-1, padded with -1), so that
the noise floor can replay the position and continue it (``value_floor``).

Each position also keeps its game's final owner of every point (``ownership``,
``board.area_ownership`` of the last board, from the mover's view: +1 the
mover's, -1 the opponent's, 0 neither): KataGo's auxiliary target (Wu 2019),
N^2 numbers per position where z is one, whose sum minus komi is the score
that decides z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from pglab.go.rules.board import area_ownership
from pglab.go.training.rl_selfplay import (
    RANDOM,
    HistoryGoEnv,
    MixedPolicy,
    game_results,
    live_steps,
    outcome_for_mover,
    play,
)


@dataclass
class ValueSet:
    """Positions (planes uint8 (M, C, N, N)), outcomes z (M,) for the player to move, the game of each."""

    planes: np.ndarray
    z: np.ndarray
    game: np.ndarray
    ply: np.ndarray
    dropped: int = 0
    games_played: int = 0
    info: dict = field(default_factory=dict)
    to_play: np.ndarray | None = None
    """int8 (M,) BLACK / WHITE to move in each position"""
    moves: np.ndarray | None = None
    """int64 (M, L) the actions from the empty board to the position, padded with -1 (one-per-game set)"""
    ownership: np.ndarray | None = None
    """int8 (M, N, N) the final owner of each point from the view of the player to move (+1 own, -1 theirs, 0)"""

    def __len__(self) -> int:
        return len(self.z)

    def subset(self, rows: np.ndarray) -> ValueSet:
        return ValueSet(
            self.planes[rows],
            self.z[rows],
            self.game[rows],
            self.ply[rows],
            to_play=None if self.to_play is None else self.to_play[rows],
            moves=None if self.moves is None else self.moves[rows],
            ownership=None if self.ownership is None else self.ownership[rows],
        )

    def inputs(self, colour: bool = False) -> np.ndarray:
        """The value net's input planes uint8 (M, C, N, N): the policy planes, plus the colour plane if asked."""
        if not colour:
            return self.planes
        from pglab.go.models.features import colour_planes

        if self.to_play is None:
            raise ValueError("this position set does not record the colour to play")
        return np.concatenate([self.planes, colour_planes(self.to_play, self.planes.shape[-1])], axis=1)

    def split_by_game(self, test_fraction: float, seed: int) -> tuple[ValueSet, ValueSet]:
        """Train/test by game (no game straddles the split); about ``test_fraction`` of the positions in test."""
        games = np.unique(self.game)
        if len(games) < 2:
            raise ValueError(f"a split by game needs at least 2 games, got {len(games)}: play more games")
        rng = np.random.default_rng(seed)
        rng.shuffle(games)
        counts = {g: int(count) for g, count in zip(*np.unique(self.game, return_counts=True))}
        test: set[int] = set()
        n_test = 0
        for g in games:
            if n_test >= test_fraction * len(self) or len(test) == len(games) - 1:
                break
            test.add(int(g))
            n_test += counts[int(g)]
        is_test = np.isin(self.game, list(test))
        return self.subset(np.flatnonzero(~is_test)), self.subset(np.flatnonzero(is_test))


def _assign_scheme(u: torch.Tensor):
    """Network per game at each step: 1 (p_sigma) before ply U-1, random at U-1, 0 (p_rho) after."""

    def assign(td):
        ply = td["ply"][:, 0]
        return torch.where(ply < u - 1, 1, torch.where(ply == u - 1, RANDOM, 0)).to(torch.int64)

    return assign


def play_scheme_batch(
    rho: nn.Module, sigma: nn.Module, games: int, board_size: int, komi: float, u_max: int, seed: int, bins: int = 4
):
    """``games`` games of the AlphaGo scheme at once: (rollout td, U (B,), z (B, T) for the mover)."""
    gen = torch.Generator().manual_seed(seed)
    u = torch.randint(1, u_max + 1, (games,), generator=gen)
    env = HistoryGoEnv(games, board_size, komi, history=bins)
    trajectory = play(env, MixedPolicy(env, [rho, sigma], _assign_scheme(u), gen, bins))
    winner, _ = game_results(trajectory)
    return trajectory, u, outcome_for_mover(trajectory, winner)


def final_owners(trajectory) -> np.ndarray:
    """int8 (B, N, N): the Tromp-Taylor owner of every point at the end of each game of ``play`` (absolute colours).

    The observation after a game's last move is its final board in absolute
    colours (``GoSelfPlayEnv`` stops flipping it to the mover's view at the end).
    """
    _, length = game_results(trajectory)
    last = (length - 1).clamp(min=0)
    boards = trajectory["next", "board"][torch.arange(trajectory.shape[0]), last].numpy()
    return np.stack([area_ownership(board) for board in boards]).astype(np.int8)


def one_per_game(
    rho: nn.Module,
    sigma: nn.Module,
    games: int,
    board_size: int,
    komi: float,
    u_max: int,
    seed: int,
    first_game: int = 0,
    bins: int = 4,
) -> ValueSet:
    """One position s_{U+1} per game of ``games`` games played at once (fewer if some end before U).

    Games are numbered ``first_game``, ``first_game + 1``, ... (their index in the whole set).
    """
    planes, z, game, ply, colour, dropped = [], [], [], [], [], 0
    trajectory, u, z_games = play_scheme_batch(rho, sigma, games, board_size, komi, u_max, seed, bins)
    live = live_steps(trajectory)
    owners = final_owners(trajectory)
    moves = np.full((games, u_max), -1, dtype=np.int64)
    for i in range(games):
        t = int(u[i])
        if t >= trajectory.shape[1] or not bool(live[i, t]):
            dropped += 1
            continue
        planes.append(trajectory["planes"][i, t].numpy())
        z.append(float(z_games[i, t]))
        game.append(first_game + i)
        ply.append(t)
        colour.append(int(trajectory["to_play"][i, t, 0]))
        moves[i, :t] = trajectory["action"][i, :t].numpy()
    kept = np.asarray(game, np.int64) - first_game
    return ValueSet(
        _stack(planes, board_size, bins),
        np.asarray(z, np.float32),
        np.asarray(game, np.int64),
        np.asarray(ply, np.int64),
        dropped=dropped,
        games_played=games,
        to_play=np.asarray(colour, np.int8),
        moves=moves[kept],
        ownership=(owners[kept] * np.asarray(colour, np.int8)[:, None, None]).astype(np.int8),
    )


def all_positions(
    rho: nn.Module,
    sigma: nn.Module,
    games: int,
    board_size: int,
    komi: float,
    u_max: int,
    seed: int,
    first_game: int = 0,
    bins: int = 4,
) -> ValueSet:
    """Every position (and its z) of ``games`` games of the same scheme, played at once, in game order."""
    planes, z, game, ply, colour, ownership = [], [], [], [], [], []
    trajectory, _, z_games = play_scheme_batch(rho, sigma, games, board_size, komi, u_max, seed, bins)
    live = live_steps(trajectory)
    owners = final_owners(trajectory)
    for i in range(games):
        steps = np.flatnonzero(live[i].numpy())
        planes.append(trajectory["planes"][i, steps].numpy())
        z.append(z_games[i, steps].numpy())
        game.append(np.full(steps.size, first_game + i, dtype=np.int64))
        ply.append(steps)
        movers = trajectory["to_play"][i, steps, 0].numpy().astype(np.int8)
        colour.append(movers)
        ownership.append((owners[i][None] * movers[:, None, None]).astype(np.int8))
    return ValueSet(
        np.concatenate(planes),
        np.concatenate(z).astype(np.float32),
        np.concatenate(game),
        np.concatenate(ply).astype(np.int64),
        games_played=games,
        to_play=np.concatenate(colour),
        ownership=np.concatenate(ownership),
    )


def _joined(parts: list[ValueSet], name: str) -> np.ndarray | None:
    arrays = [getattr(part, name) for part in parts]
    return None if any(array is None for array in arrays) else np.concatenate(arrays)


def concatenate(parts: list[ValueSet]) -> ValueSet:
    """The parts one after another (chunks in game order): positions, dropped and played games add up."""
    return ValueSet(
        np.concatenate([part.planes for part in parts]),
        np.concatenate([part.z for part in parts]),
        np.concatenate([part.game for part in parts]),
        np.concatenate([part.ply for part in parts]),
        dropped=sum(part.dropped for part in parts),
        games_played=sum(part.games_played for part in parts),
        to_play=_joined(parts, "to_play"),
        moves=_joined(parts, "moves"),
        ownership=_joined(parts, "ownership"),
    )


def first_positions(s: ValueSet, n_positions: int) -> ValueSet:
    """The first ``n_positions`` positions in game order: whole games, the last one cut short.

    The all-positions set is played in fixed chunks planned ahead; cutting by
    game order (never by which chunk finished first) keeps it the same set on
    any executor. ``games_used`` counts the games that contribute a position.
    """
    if len(s) < n_positions:
        raise ValueError(f"{len(s)} positions, {n_positions} needed: play more games")
    cut = s.subset(np.arange(n_positions))
    return ValueSet(
        cut.planes,
        cut.z,
        cut.game,
        cut.ply,
        games_played=s.games_played,
        info={"games_used": int(len(np.unique(cut.game)))},
        to_play=cut.to_play,
        moves=cut.moves,
        ownership=cut.ownership,
    )


def _stack(planes: list, board_size: int, bins: int) -> np.ndarray:
    from pglab.go.models.features import num_planes

    if planes:
        return np.stack(planes)
    return np.zeros((0, num_planes(bins), board_size, board_size), dtype=np.uint8)
