"""A round-robin tournament of Go agents and GNU Go levels, in spawned worker processes.

AlphaGo's evaluation (Silver et al. 2016, Methods "Evaluation"; Extended
Data Table 7) rated its variants and other programs by a Bradley-Terry fit
to tournament games. Here every pair of entrants plays ``games_per_pair``
games with colours alternating (game k of a pair: the first-named entrant is
Black for even k); GNU Go plays through GTP with its random seed set per game,
so its games differ. Each game's seed comes from (seed, game index) alone, so
the games do not depend on the number of workers, and a game already stored
(SGF with matching info) is not replayed after a kill.

Entrants are plain dicts: ``{"name", "kind": random | rollout | sl | rl |
mcts | gnugo, ...}`` with ``level`` for GNU Go and ``lam`` / ``prior``
(``sl`` or ``uniform``) / ``simulations`` for MCTS; models come from
checkpoint paths loaded once per worker. Finished games are scored by GNU
Go's ``final_score`` (dead stones removed) on a separate scorer engine.
"""
from __future__ import annotations

import functools
import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .record import GameRecord
from .workers import run_jobs

AGENT_KINDS = ("random", "rollout", "sl", "rl", "mcts", "gnugo")
_WORKER: dict = {}


def mcts_name(lam: float) -> str:
    """'mcts_lambda_0', 'mcts_lambda_0.5', 'mcts_lambda_1' (the metric names of the issue)."""
    return f"mcts_lambda_{float(lam):g}"


@dataclass(frozen=True)
class Job:
    index: int
    black: str
    white: str
    seed: int


@dataclass
class Setup:
    """What every worker needs to build the players (picklable)."""

    entrants: dict[str, dict]
    checkpoints: dict[str, str]
    board_size: int = 9
    komi: float = 7.5
    mcts: dict = field(default_factory=dict)      # MCTSConfig kwargs shared by all MCTS entrants
    policy_sampling: bool = True                  # p_sigma / p_rho sample their moves (AlphaGo's evaluation)
    scorer_level: int = 1
    rollout_impl: str = "numpy"                   # "numpy": rollout.playout_batch; "fast": fast_rollout.FastRollout
    gtp_timeout: float = 60.0

    def fingerprint(self, job: Job) -> str:
        """A hash of everything that decides a game (a stored game with another one is replayed)."""
        # The networks' weights too: a game stored before a retraining must be played again.
        weights = {k: _digest(v) for k, v in sorted(self.checkpoints.items())}
        blob = json.dumps([self.entrants[job.black], self.entrants[job.white], self.board_size, self.komi,
                           self.mcts, self.policy_sampling, self.rollout_impl, job.seed, weights], sort_keys=True)
        return "h" + hashlib.sha1(blob.encode()).hexdigest()[:12]


@functools.lru_cache(maxsize=64)
def _digest_of(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()[:12]


def _digest(path: str) -> str:
    """Content hash of a checkpoint ("missing" if absent), cached per (path, mtime, size)."""
    p = Path(path)
    if not p.is_file():
        return "missing"
    st = p.stat()
    return _digest_of(str(p), st.st_mtime_ns, st.st_size)


def schedule(names: Sequence[str], games_per_pair: int, seed: int,
             skip: Sequence[Sequence[str]] = ()) -> list[Job]:
    """Round robin: every unordered pair (minus ``skip``) plays ``games_per_pair`` games, colours alternating."""
    from .selfplay_data import game_seed

    if games_per_pair < 1:
        raise ValueError(f"games_per_pair must be >= 1, got {games_per_pair}")
    skipped = {frozenset(p) for p in skip}
    jobs = []
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            if frozenset((names[a], names[b])) in skipped:
                continue
            for k in range(games_per_pair):
                black, white = (names[a], names[b]) if k % 2 == 0 else (names[b], names[a])
                index = len(jobs)
                jobs.append(Job(index, black, white, game_seed(seed, index)))
    return jobs


def cost(setup: Setup, job: Job) -> float:
    """A rough relative cost, to start the slow (MCTS) games first and balance the workers."""
    def one(name):
        e = setup.entrants[name]
        if e["kind"] != "mcts":
            return 1.0
        sims = e.get("simulations", setup.mcts.get("simulations", 1))
        return 1.0 + sims * (5.0 if e.get("lam", 0.5) > 0 else 1.0)
    return one(job.black) + one(job.white)


# -------------------------------------------------------------- the workers
def _init_worker(setup: Setup) -> None:
    import torch

    torch.set_num_threads(1)
    _WORKER.clear()
    _WORKER.update(setup=setup, models={}, engines={})


def _model(key: str):
    from .checkpoint import load_model

    models = _WORKER["models"]
    if key not in models:
        path = _WORKER["setup"].checkpoints.get(key)
        if not path:
            raise ValueError(f"no checkpoint given for {key!r}")
        models[key] = load_model(path)
    return models[key]


def _engine(level: int, role: str):
    from .gtp_client import GtpClient

    setup, engines = _WORKER["setup"], _WORKER["engines"]
    key = (role, level)
    if key not in engines:
        engines[key] = GtpClient.gnugo(level=level, board_size=setup.board_size, komi=setup.komi,
                                       timeout=setup.gtp_timeout)
    return engines[key]


def _close_engines() -> None:
    for client in _WORKER.get("engines", {}).values():
        client.close()
    _WORKER.get("engines", {}).clear()


def _playout_many():
    """The batched playout of p_pi used by the MCTS rollouts (None: the numpy ``playout_batch``)."""
    setup, models = _WORKER["setup"], _WORKER["models"]
    if setup.rollout_impl == "numpy":
        return None
    if "fast_rollout" not in models:
        from .fast_rollout import FastRollout  # the compiled rollout of branch gofast

        models["fast_rollout"] = FastRollout.from_checkpoint(setup.checkpoints["rollout"], komi=setup.komi)
    return models["fast_rollout"].playout_many


def make_player(name: str, seed: int):
    """The Player for entrant ``name`` in this worker (a fresh agent per game)."""
    from .agents import RandomAgent, RolloutAgent, SLAgent
    from .match import AgentPlayer, GtpPlayer
    from .mcts import MCTSAgent, MCTSConfig, build_mcts

    setup = _WORKER["setup"]
    e = setup.entrants[name]
    kind = e["kind"]
    if kind == "gnugo":
        # A fresh engine per game: GNU Go's moves after set_random_seed still depend on the games
        # that the process played before, so a reused engine would make a resumed run differ.
        from .gtp_client import GtpClient

        client = GtpClient.gnugo(level=int(e["level"]), seed=seed, board_size=setup.board_size,
                                 komi=setup.komi, timeout=setup.gtp_timeout)
        _WORKER["engines"][("game", name)] = client
        return GtpPlayer(client, name)
    if kind == "random":
        agent = RandomAgent(seed)
    elif kind == "rollout":
        agent = RolloutAgent(_model("rollout"), seed)
    elif kind in ("sl", "rl"):
        agent = SLAgent(_model(kind), seed, greedy=not setup.policy_sampling, name=name)
    elif kind == "mcts":
        cfg = MCTSConfig(**{**setup.mcts, **({"simulations": e["simulations"]} if "simulations" in e else {})})
        lam = float(e.get("lam", 0.5))
        prior = _model("sl") if e.get("prior", "sl") == "sl" else None
        fast = _playout_many() if lam > 0 else None
        agent = MCTSAgent(build_mcts(prior, _model("value") if lam < 1 else None,
                                     _model("rollout") if lam > 0 and fast is None else None, lam, cfg, seed,
                                     playout_many=fast), name=name)
    else:
        raise ValueError(f"unknown entrant kind {kind!r}: expected one of {', '.join(AGENT_KINDS)}")
    player = AgentPlayer(agent)
    player.name = name
    return player


class _Timed:
    """A Player wrapper that adds up the seconds spent choosing moves (and MCTS simulations)."""

    def __init__(self, player):
        self.player, self.name, self.seconds, self.cpu_seconds = player, player.name, 0.0, 0.0

    def new_game(self, board_size, komi):
        self.player.new_game(board_size, komi)

    def genmove(self, color):
        t, c = time.perf_counter(), time.process_time()  # CPU time: this process only (not GNU Go's)
        try:
            return self.player.genmove(color)
        finally:
            self.seconds += time.perf_counter() - t
            self.cpu_seconds += time.process_time() - c

    def play(self, color, action):
        self.player.play(color, action)

    @property
    def simulations(self) -> int:
        mcts = getattr(getattr(self.player, "agent", None), "mcts", None)
        return mcts.simulations_run if mcts is not None else 0


def play_job(job: Job) -> tuple[int, GameRecord]:
    """Play one scheduled game in this worker; the record's info holds seed, times and simulations."""
    from .match import play_game

    setup = _WORKER["setup"]
    start = time.perf_counter()
    black = _Timed(make_player(job.black, job.seed))
    white = _Timed(make_player(job.white, job.seed + 1))
    try:
        record = play_game(black, white, setup.board_size, setup.komi, scorer=_engine(setup.scorer_level, "scorer"))
    finally:
        for key in [k for k in _WORKER["engines"] if k[0] == "game"]:
            _WORKER["engines"].pop(key).close()
    record.info.update(index=job.index, seed=job.seed, spec=setup.fingerprint(job),
                       seconds=round(time.perf_counter() - start, 3),
                       black_seconds=round(black.seconds, 3), white_seconds=round(white.seconds, 3),
                       black_cpu_seconds=round(black.cpu_seconds, 3), white_cpu_seconds=round(white.cpu_seconds, 3),
                       black_sims=black.simulations, white_sims=white.simulations,
                       black_moves=(len(record.moves) + 1) // 2, white_moves=len(record.moves) // 2)
    return job.index, record


def run_games(setup: Setup, jobs: Sequence[Job], workers: int = 1,
              on_game: Callable[[int, GameRecord], None] | None = None,
              stall_seconds: float = 900.0) -> dict[int, GameRecord]:
    """Play ``jobs`` over ``workers`` spawned processes (slow games first); index -> record."""
    from .gtp_client import find_gnugo

    find_gnugo()  # fail early with the install hint
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    order = sorted(jobs, key=lambda j: -cost(setup, j))
    out: dict[int, GameRecord] = {}

    def collect(i, rec):
        out[i] = rec
        if on_game:
            on_game(i, rec)

    run_jobs(order, play_job, collect, workers=workers, initializer=_init_worker, initargs=(setup,),
             close=_close_engines, stall_seconds=stall_seconds, what="tournament game")
    return out


def sgf_name(job: Job) -> str:
    return f"game_{job.index:04d}_{job.black}_vs_{job.white}.sgf"


def stored_games(setup: Setup, jobs: Sequence[Job], sgf_dir: str | Path) -> dict[int, GameRecord]:
    """Games of ``jobs`` already in ``sgf_dir`` with the same fingerprint (a resumed run skips them)."""
    from .sgf import read_sgf

    done = {}
    for job in jobs:
        path = Path(sgf_dir) / sgf_name(job)
        if not path.is_file():
            continue
        try:
            rec = read_sgf(path)
        except ValueError:
            continue  # a damaged leftover is played again
        if rec.info.get("spec") == setup.fingerprint(job) and rec.result:
            done[job.index] = rec
    return done


def score_of(record: GameRecord, name: str) -> float:
    """1 if ``name`` won the game, 0 if it lost, ½ for a draw or no result."""
    from .board import BLACK, WHITE

    color = BLACK if record.black == name else WHITE if record.white == name else None
    if color is None:
        raise ValueError(f"{name} did not play this game")
    w = record.winner
    return 0.5 if w == 0 else float(w == color)
