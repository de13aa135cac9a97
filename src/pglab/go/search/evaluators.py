"""The interface between the search and the models: priors P(s, ·) and leaf values V(s_L).

AlphaGo (Silver et al. 2016, Methods "Search algorithm") expands a leaf with
the prior probabilities of the SL policy p_sigma and evaluates it by mixing
the value network with the outcome z_L of a fast rollout with p_pi:

    V(s_L) = (1 - λ) v_θ(s_L) + λ z_L                       (AlphaGo eq. for the leaf value)

Every value here is from the view of the **player to move** in s_L (the
search negates it on the way up). A batch of leaves is a ``Positions``
object, which computes boards, legality and input planes once and shares
them between the prior and the evaluators (both networks read the same
planes), so a batch of K leaves costs one forward pass per network.

Rollouts take any callable ``playout(state, seed) -> z_black`` (Tromp-Taylor
outcome for Black: +1 / -1 / 0; the state is not modified) or a batched
``playout_many(states, seed) -> array``: the default wraps the numpy
``pglab.go.models.rollout_numpy.playout_batch``, a faster C-level one can be dropped in.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import pyspiel
import torch

from pglab.go.models.features import eyes_batch, num_planes
from pglab.go.models.features_compiled import encode_batch
from pglab.go.models.networks import net_config
from pglab.go.models.rollout_numpy import playout_batch
from pglab.go.rules.board import BLACK, board_from_state, game_board_size

Playout = Callable[[pyspiel.State, int], float]
PlayoutMany = Callable[[Sequence[pyspiel.State], int], np.ndarray]


class Positions:
    """A batch of non-terminal states with lazily computed, shared arrays."""

    def __init__(self, states: Sequence[pyspiel.State]):
        self._states = list(states)
        self._count = len(self._states)
        self.n = game_board_size(self._states[0].get_game()) if self._states else 0
        self._boards: np.ndarray | None = None
        self._legal: np.ndarray | None = None
        self._to_play: np.ndarray | None = None
        self._sensible: np.ndarray | None = None
        self._history: np.ndarray | None = None
        self._make_states: Callable[[], list] | None = None
        self.leaves: tuple | None = None
        """the compiled boards (``fast_board.new_stack``, first len(self) rows) when built by the tree search"""
        self._planes: dict[tuple[int, bool], np.ndarray] = {}

    @classmethod
    def from_arrays(
        cls,
        n: int,
        boards: np.ndarray,
        to_play: np.ndarray,
        legal: np.ndarray,
        sensible: np.ndarray,
        history: np.ndarray,
        leaves: tuple | None = None,
        make_states: Callable[[], list] | None = None,
    ) -> Positions:
        """Positions already computed on compiled boards (the tree search's leaves).

        ``boards`` (B, N, N) int8, ``to_play`` (B,), ``legal`` / ``sensible`` (B, N*N + 1) bool,
        ``history`` (B, H) the last moves, most recent first (-1 = none); ``make_states`` builds
        the pyspiel states on demand (for evaluators that need them).
        """
        pos = cls([])
        pos.n, pos._count = int(n), len(boards)
        pos._boards, pos._to_play, pos._legal, pos._sensible, pos._history = boards, to_play, legal, sensible, history
        pos.leaves, pos._make_states = leaves, make_states
        return pos

    @property
    def states(self) -> list:
        if self._make_states is not None and not self._states:
            self._states = list(self._make_states())
        return self._states

    def __len__(self) -> int:
        return self._count

    @property
    def boards(self) -> np.ndarray:
        if self._boards is None:
            self._boards = np.stack([board_from_state(state, self.n) for state in self.states])
        return self._boards

    @property
    def to_play(self) -> np.ndarray:
        """(B,) BLACK / WHITE."""
        if self._to_play is None:
            self._to_play = np.array(
                [BLACK if state.current_player() == 0 else -BLACK for state in self.states], dtype=np.int8
            )
        return self._to_play

    @property
    def legal(self) -> np.ndarray:
        """(B, N*N + 1) OpenSpiel's legal actions (ko included)."""
        if self._legal is None:
            self._legal = np.stack([np.asarray(state.legal_actions_mask(), dtype=bool) for state in self.states])
        return self._legal

    def sensible(self) -> np.ndarray:
        """Legal moves that do not fill one's own eye; pass is always offered (the search weighs it)."""
        if self._sensible is not None:
            return self._sensible
        mask = self.legal.copy()
        p = self.n * self.n
        mask[:, :p] &= ~eyes_batch(self.boards, self.to_play)
        mask[:, p] = True
        return mask

    def planes(self, bins: int, colour: bool = False) -> torch.Tensor:
        """float (B, C, N, N) network input (``features.encode_batch`` with the last ``bins`` moves, and
        the colour-to-play plane if ``colour``; its compiled twin ``features_compiled.encode_batch``)."""
        if (bins, colour) not in self._planes:
            self._planes[bins, colour] = encode_batch(
                self.boards, self.to_play, self.history(bins), self.legal, bins, colour
            )
        return torch.from_numpy(self._planes[bins, colour]).float()

    def history(self, length: int) -> np.ndarray:
        """(B, length) int64 the last moves, most recent first (-1 before the game's start)."""
        if self._history is not None and self._history.shape[1] >= length:
            return self._history[:, :length]
        hist = np.full((len(self), length), -1, dtype=np.int64)
        for i, s in enumerate(self.states):
            recent_moves = s.history()[::-1][:length]
            hist[i, : len(recent_moves)] = recent_moves
        return hist


def bins_of(net: torch.nn.Module) -> int:
    """The feature ``bins`` a network was built for, from its number of input planes."""
    planes = int(net_config(net)["in_planes"])
    bins = (planes - 5) // 5
    if bins < 1 or num_planes(bins) != planes:
        raise ValueError(
            f"a network with {planes} input planes does not match pglab.go.models.features (expected 5 * bins + 5)"
        )
    return bins


def _check_board(net: torch.nn.Module, n: int) -> None:
    size = int(net_config(net).get("board_size", n))
    if size != n:
        raise ValueError(f"the network is for {size}x{size} boards, not {n}x{n}")


def inference_module(net: torch.nn.Module) -> Callable[[torch.Tensor], torch.Tensor]:
    """``net`` traced and frozen for CPU inference (``torch.jit.optimize_for_inference``), or ``net``.

    Same outputs up to float rounding (checked on a random input); the trace
    drops the Python overhead of the modules' calls, about 15% of a forward
    pass of the 9x9 CNNs on one thread.
    """
    config = net_config(net)
    n, planes = int(config.get("board_size", 9)), int(config["in_planes"])
    planes += int(bool(getattr(net, "colour_plane", False)))  # the value net's colour-to-play plane
    x = (torch.rand(4, planes, n, n) < 0.3).float()
    try:
        with torch.inference_mode(), warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)  # torch.compile would cost seconds per shape
            fast = torch.jit.optimize_for_inference(torch.jit.trace(net.eval(), x, check_trace=False))
            traced_matches = torch.allclose(fast(x), net(x), rtol=1e-4, atol=1e-5)
    except Exception:  # an untraceable network simply runs as it is
        return net
    return fast if traced_matches else net


# --------------------------------------------------------------------- priors
class Prior(Protocol):
    def __call__(self, pos: Positions) -> np.ndarray:
        """(B, N*N + 1) probabilities over actions; every sensible move gets mass > 0."""


class UniformPrior:
    """Equal prior on every sensible move (AlphaGo's variants without a policy network)."""

    def __call__(self, pos: Positions) -> np.ndarray:
        mask = pos.sensible().astype(np.float64)
        return mask / mask.sum(1, keepdims=True)


class PolicyPrior:
    """P(s, a) = p_sigma(a | s) over the sensible moves (softmax at ``temperature``).

    AlphaGo used the SL policy, not the stronger RL policy, for the priors:
    its broader distribution searched better.
    """

    def __init__(self, net: torch.nn.Module, temperature: float = 1.0, optimize: bool = False):
        if temperature <= 0:
            raise ValueError(f"temperature must be positive, got {temperature}")
        self.net, self.bins, self.temperature = net.eval(), bins_of(net), float(temperature)
        self.forward = inference_module(self.net) if optimize else self.net

    def __call__(self, pos: Positions) -> np.ndarray:
        _check_board(self.net, pos.n)
        with torch.inference_mode():
            logits = self.forward(pos.planes(self.bins)).double().numpy() / self.temperature
        z = np.where(pos.sensible(), logits, -np.inf)
        z = np.exp(z - z.max(1, keepdims=True))
        return z / z.sum(1, keepdims=True)


# ----------------------------------------------------------------- evaluators
class Evaluator(Protocol):
    def __call__(self, pos: Positions, rng: np.random.Generator) -> np.ndarray:
        """(B,) values in [-1, 1] for the player to move in each state."""


class ValueNetEvaluator:
    """v_θ(s): the value network's tanh output, already from the player to move's view."""

    def __init__(self, net: torch.nn.Module, optimize: bool = False):
        self.net, self.bins = net.eval(), bins_of(net)
        self.forward = inference_module(self.net) if optimize else self.net

    def __call__(self, pos: Positions, rng: np.random.Generator) -> np.ndarray:
        _check_board(self.net, pos.n)
        with torch.inference_mode():
            return self.forward(pos.planes(self.bins, getattr(self.net, "colour_plane", False))).double().numpy()


class UniformRolloutPolicy:
    """Logits 0 for every move: ``playout_batch`` with it plays uniformly over sensible moves."""

    def logits_batch(self, boards: np.ndarray, to_play, history=None) -> np.ndarray:
        b, n = boards.shape[0], boards.shape[1]
        return np.zeros((b, n * n + 1))


def batch_playout(policy) -> PlayoutMany:
    """``playout_many(states, seed)`` from a p_pi with ``logits_batch`` (numpy, batched over games)."""

    def playout_many(states: Sequence[pyspiel.State], seed: int) -> np.ndarray:
        return playout_batch(policy, [state.clone() for state in states], np.random.default_rng(seed))

    return playout_many


class RolloutEvaluator:
    """z_L: the outcome of one playout from s_L, for the player to move.

    Give either ``playout_many`` (batched over the leaves) or ``playout`` (one
    state at a time, e.g. a C++ rollout); each call gets a fresh seed from
    the search's generator, so a search is reproducible from its seed.
    """

    def __init__(self, playout_many: PlayoutMany | None = None, playout: Playout | None = None):
        if (playout_many is None) == (playout is None):
            raise ValueError("give exactly one of playout_many and playout")
        self.playout_many, self.playout = playout_many, playout

    @classmethod
    def random(cls) -> RolloutEvaluator:
        """Uniformly random sensible playouts (AlphaGo's baseline has none; the floor of rollouts)."""
        return cls(batch_playout(UniformRolloutPolicy()))

    @classmethod
    def policy(cls, rollout_policy) -> RolloutEvaluator:
        """Playouts sampled from p_pi (``pglab.go.models.rollout_numpy.RolloutPolicy``)."""
        return cls(batch_playout(rollout_policy))

    def __call__(self, pos: Positions, rng: np.random.Generator) -> np.ndarray:
        if self.playout_many is not None:
            z_black = np.asarray(self.playout_many(pos.states, int(rng.integers(2**31 - 1))), dtype=np.float64)
        else:
            playout = self.playout
            assert playout is not None  # __init__ takes exactly one of the two
            seeds = rng.integers(2**31 - 1, size=len(pos))
            z_black = np.array([playout(s, int(k)) for s, k in zip(pos.states, seeds)], dtype=np.float64)
        return z_black * pos.to_play  # Black's outcome -> the player to move's


class CompiledRolloutEvaluator:
    """z_L from ``FastRollout`` (compiled p_pi): straight from the leaves' compiled boards when the
    search gives them (``Positions.leaves``), else from the pyspiel states; one seed per batch."""

    def __init__(self, fast):
        self.fast = fast

    def __call__(self, pos: Positions, rng: np.random.Generator) -> np.ndarray:
        seed = int(rng.integers(2**31 - 1))
        if pos.leaves is not None and hasattr(self.fast, "playout_boards"):
            z_black = self.fast.playout_boards(pos.leaves, len(pos), seed)
        else:
            z_black = np.asarray(self.fast.playout_many(pos.states, seed), dtype=np.float64)
        return z_black * pos.to_play


class MixEvaluator:
    """(1 - λ) v_θ(s_L) + λ z_L; λ = 0 skips the rollouts, λ = 1 the value network."""

    def __init__(self, value: Evaluator | None, rollout: Evaluator | None, lam: float = 0.5):
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lambda must be in [0, 1], got {lam}")
        if lam < 1 and value is None:
            raise ValueError(f"lambda = {lam} < 1 needs a value evaluator")
        if lam > 0 and rollout is None:
            raise ValueError(f"lambda = {lam} > 0 needs a rollout evaluator")
        self.value, self.rollout, self.lam = value, rollout, float(lam)

    def __call__(self, pos: Positions, rng: np.random.Generator) -> np.ndarray:
        out = np.zeros(len(pos))
        if self.lam < 1 and self.value is not None:  # never None here: checked in __init__
            out += (1 - self.lam) * self.value(pos, rng)
        if self.lam > 0 and self.rollout is not None:
            out += self.lam * self.rollout(pos, rng)
        return out
