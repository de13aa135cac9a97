"""Agents without search: ``select_action(state) -> action`` on a pyspiel Go state.

The same interface serves the match referee, the GTP engine, and later the
MCTS agents of phase 3 (an MCTS agent is one more class with
``select_action``). Every agent that samples takes a seed or a numpy
Generator. Policies follow Silver et al. 2016: p_sigma (SL network), p_pi
(rollout), and uniform random play as the floor.

Sensibleness (AlphaGo's rollout/"sensible" rule): by default agents never
fill their own eyes; they pass when no other legal move is left.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
import pyspiel

from pglab.go.rules.board import board_from_state, game_board_size, to_play

if TYPE_CHECKING:  # torch is imported where a network runs: the GTP engine answers before it is loaded
    import torch


@runtime_checkable
class Agent(Protocol):
    name: str

    def select_action(self, state: pyspiel.State) -> int: ...


def _rng(seed_or_rng) -> np.random.Generator:
    if isinstance(seed_or_rng, np.random.Generator):
        return seed_or_rng
    return np.random.default_rng(seed_or_rng)


def legal_mask(state: pyspiel.State, sensible: bool = True, board: np.ndarray | None = None) -> np.ndarray:
    """Legal actions (N*N + 1,) from OpenSpiel, without own-eye fills if ``sensible``.

    Pass is legal but only offered when nothing else is (agents that want to
    pass earlier, like p_sigma, set it back). ``board`` saves recomputing it.
    """
    legal = np.array(state.legal_actions_mask(), dtype=bool)
    p = legal.shape[0] - 1
    if sensible:
        from pglab.go.models.features import eyes_batch

        if board is None:
            board = board_from_state(state, game_board_size(state.get_game()))
        legal[:p] &= ~eyes_batch(board[None], to_play(state))[0]
    legal[p] = not legal[:p].any()
    return legal


class RandomAgent:
    """Uniform over sensible legal moves."""

    def __init__(self, seed=0, sensible: bool = True):
        self.rng = _rng(seed)
        self.sensible = sensible
        self.name = "random"

    def select_action(self, state: pyspiel.State) -> int:
        return int(self.rng.choice(np.flatnonzero(legal_mask(state, self.sensible))))


def _choose(logits: np.ndarray, legal: np.ndarray, greedy: bool, temperature: float, rng: np.random.Generator) -> int:
    z = np.where(legal, logits, -np.inf)
    if greedy:
        return int(np.argmax(z))
    z = (z - z.max()) / temperature
    prob = np.exp(z)
    prob /= prob.sum()
    # what rng.choice(len(prob), p=prob) does (same draw, same action) without its
    # argument checks, which cost more than a compiled p_pi move
    cdf = np.cumsum(prob)
    cdf /= cdf[-1]
    return int(np.searchsorted(cdf, rng.random(), side="right"))


class SLAgent:
    """Plays p_sigma(a | s) (or p_rho: the same network): argmax, or a sample at ``temperature``.

    Pass is allowed when the network prefers it over every sensible move.
    """

    def __init__(
        self,
        net: torch.nn.Module,
        seed=0,
        greedy: bool = True,
        temperature: float = 1.0,
        bins: int = 4,
        sensible: bool = True,
        name: str = "sl",
    ):
        if temperature <= 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        self.net = net.eval()
        self.rng = _rng(seed)
        self.greedy, self.temperature, self.bins, self.sensible = greedy, temperature, bins, sensible
        self.name = name

    def logits(self, state: pyspiel.State) -> np.ndarray:
        n = game_board_size(state.get_game())
        size = getattr(self.net, "board_size", n)
        if size != n:
            raise ValueError(f"{self.name}: the network is for {size}x{size} boards, not {n}x{n}")
        import torch

        from pglab.go.models.features import encode

        legal = np.asarray(state.legal_actions_mask(), dtype=bool)
        x = encode(board_from_state(state, n), to_play(state), state.history()[::-1], legal, self.bins)
        with torch.inference_mode():
            return self.net(torch.from_numpy(x[None]).float())[0].numpy()

    def select_action(self, state: pyspiel.State) -> int:
        legal = legal_mask(state, self.sensible)
        legal[-1] = True
        return _choose(self.logits(state), legal, self.greedy, self.temperature, self.rng)


class RolloutAgent:
    """Plays the fast rollout policy p_pi: a sample (default) or its argmax.

    With ``fast=True`` (default) the logits and the sensible-legal mask come
    from the compiled board (``rollout_compiled.FastRollout.logits``, equal to
    ``RolloutPolicy.logits`` and ``legal_mask``); a tactical p_pi or
    ``sensible=False`` uses the numpy path.
    """

    def __init__(
        self,
        policy,
        seed=0,
        greedy: bool = False,
        temperature: float = 1.0,
        sensible: bool = True,
        name: str = "rollout",
        fast: bool = True,
    ):
        if temperature <= 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        self.policy = policy
        self.rng = _rng(seed)
        self.greedy, self.temperature, self.sensible = greedy, temperature, sensible
        self.name = name
        self.fast = bool(fast) and sensible and not getattr(policy, "tactical", False)
        self._fast: dict = {}

    def _compiled(self, state: pyspiel.State):
        from pglab.go.models.rollout_compiled import FastRollout
        from pglab.go.rules.board import game_komi

        game = state.get_game()
        key = (game_board_size(game), game_komi(game))
        if key not in self._fast:
            self._fast[key] = FastRollout.from_policy(self.policy, *key)
        return self._fast[key]

    def select_action(self, state: pyspiel.State) -> int:
        if self.fast:
            logits, legal = self._compiled(state).logits(state)
        else:
            board = board_from_state(state, game_board_size(state.get_game()))
            legal = legal_mask(state, self.sensible, board)
            logits = self.policy.logits(board, to_play(state), state.history()[-1:-3:-1])
        legal[-1] = True
        return _choose(logits, legal, self.greedy, self.temperature, self.rng)


AGENT_KINDS = ("random", "rollout", "sl", "mcts")


def make_agent(
    kind: str,
    checkpoint: str | None = None,
    seed=0,
    greedy: bool | None = None,
    value_checkpoint: str | None = None,
    rollout_checkpoint: str | None = None,
    lam: float = 0.5,
    simulations: int = 200,
    c_puct: float = 5.0,
    batch_size: int = 8,
) -> Agent:
    """An agent by name: 'random', 'rollout', 'sl' or 'mcts' (all but 'random' need a checkpoint).

    'mcts' is PUCT search (``pglab.go.search.mcts``) with p_sigma priors from ``checkpoint``, leaf value
    (1 - lam) v_theta + lam z from ``value_checkpoint`` (needed if lam < 1) and p_pi rollouts from
    ``rollout_checkpoint`` (needed if lam > 0).
    """
    from pglab.go.models.checkpoint import load_model

    if kind == "random":
        return RandomAgent(seed)
    if kind == "mcts":
        from pglab.go.search.mcts import MCTSAgent, MCTSConfig, build_mcts

        if checkpoint is None:
            raise ValueError("agent 'mcts' needs a policy checkpoint for its priors")
        if lam < 1 and value_checkpoint is None:
            raise ValueError(f"agent 'mcts' with lambda {lam:g} < 1 needs a value checkpoint")
        if lam > 0 and rollout_checkpoint is None:
            raise ValueError(f"agent 'mcts' with lambda {lam:g} > 0 needs a rollout checkpoint")
        mcts = build_mcts(
            load_model(checkpoint, "policy"),
            load_model(value_checkpoint, "value") if lam < 1 and value_checkpoint is not None else None,
            load_model(rollout_checkpoint, "rollout") if lam > 0 and rollout_checkpoint is not None else None,
            lam,
            MCTSConfig(simulations=simulations, c_puct=c_puct, batch_size=batch_size),
            seed,
        )
        return MCTSAgent(mcts, name=f"mcts_lambda_{lam:g}")
    if kind not in AGENT_KINDS:
        raise ValueError(f"unknown agent {kind!r}: expected one of {', '.join(AGENT_KINDS)}")
    if checkpoint is None:
        raise ValueError(f"agent {kind!r} needs a checkpoint file")
    if kind == "sl":
        return SLAgent(load_model(checkpoint, "policy"), seed, greedy=True if greedy is None else greedy)
    return RolloutAgent(load_model(checkpoint, "rollout"), seed, greedy=False if greedy is None else greedy)
