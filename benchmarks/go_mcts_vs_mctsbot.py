"""pglab's MCTS (p_sigma + v_θ + compiled p_pi, λ = 0.5) against OpenSpiel's C++ MCTSBot at equal time per move.

    python benchmarks/go_mcts_vs_mctsbot.py [--games 20] [--sims 400] [--lam 0.5] [--batch 16] ...

Equal wall time per move, measured in this run on one core (one torch
thread): pglab's seconds per move at ``--sims`` simulations and MCTSBot's
simulations per second (UCT c = 2, one uniformly random rollout per
simulation) are timed, interleaved, on the same mid-game positions (best of
``--rounds``); MCTSBot then gets the simulations it runs in pglab's time.
Then ``--games`` games with distinct seeds, colours alternating, komi 7.5,
scored by GNU Go's ``final_score`` (Chinese area scoring) over GTP, or by
pyspiel's Tromp-Taylor area if GNU Go is missing. Prints each game, the win
rate of pglab with a Wilson 95% interval and both sides' simulations per move
and seconds per move over the games.
"""

from __future__ import annotations

import argparse
import shutil
import time

import torch


class MCTSBotAgent:
    """``pyspiel.MCTSBot`` with random rollouts behind the ``select_action(state)`` interface (timed)."""

    def __init__(self, game, simulations: int, seed: int, uct_c: float = 2.0):
        import pyspiel

        self.simulations, self.name = simulations, f"mctsbot_{simulations}"
        self.bot = pyspiel.MCTSBot(
            game, pyspiel.RandomRolloutEvaluator(1, seed), uct_c, simulations, 1000, False, seed, False
        )
        self.seconds, self.moves = 0.0, 0

    def select_action(self, state) -> int:
        t = time.perf_counter()
        action = int(self.bot.step(state))
        self.seconds += time.perf_counter() - t
        self.moves += 1
        return action


class Timed:
    """Seconds per move of an agent (for the sides' time per move over the games)."""

    def __init__(self, agent):
        self.agent, self.name, self.seconds, self.moves = agent, agent.name, 0.0, 0

    def reset(self):
        if hasattr(self.agent, "reset"):
            self.agent.reset()

    def select_action(self, state) -> int:
        t = time.perf_counter()
        action = self.agent.select_action(state)
        self.seconds += time.perf_counter() - t
        self.moves += 1
        return action


def calibrate(make_search, game, states, sims: int, rounds: int) -> tuple[float, float]:
    """(pglab seconds per move at ``sims``, MCTSBot simulations per second), interleaved, best of ``rounds``."""
    import pyspiel

    ours, bot_rate = float("inf"), 0.0
    search = make_search(0)
    search.search(states[0])  # warm-up
    for r in range(rounds):
        t = time.perf_counter()
        for s in states:
            search.reset()
            search.search(s)
        ours = min(ours, (time.perf_counter() - t) / len(states))
        bot = pyspiel.MCTSBot(game, pyspiel.RandomRolloutEvaluator(1, r), 2.0, sims, 1000, False, r, False)
        t = time.perf_counter()
        for s in states:
            bot.step(s)
        bot_rate = max(bot_rate, sims * len(states) / (time.perf_counter() - t))
    return ours, bot_rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sl", default="data/go/sl/sl_policy.pt")
    ap.add_argument("--value", default="data/go/value/value_net.pt")
    ap.add_argument("--rollout", default="data/go/rollout/rollout_policy.pt")
    ap.add_argument("--games", type=int, default=20)
    ap.add_argument("--sims", type=int, default=400, help="pglab's simulations per move")
    ap.add_argument("--lam", type=float, default=0.5)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threshold", type=int, default=0, help="MCTSConfig.expand_threshold (AlphaGo's n_thr)")
    ap.add_argument("--seed", type=int, default=1000, help="game g uses seed + g for both sides")
    args = ap.parse_args()
    if args.games < 1 or args.sims < 1:
        raise SystemExit("--games and --sims must be >= 1")
    torch.set_num_threads(1)

    from tqdm import tqdm

    from pglab.go.models.checkpoint import load_model
    from pglab.go.models.rollout_compiled import FastRollout
    from pglab.go.play.match import AgentPlayer, play_game, wilson_interval
    from pglab.go.play.measure import sample_states
    from pglab.go.search.mcts import MCTSAgent, MCTSConfig, build_mcts

    komi, lam = 7.5, args.lam
    sl = load_model(args.sl, "policy")
    vn = load_model(args.value, "value") if lam < 1 else None
    fast = FastRollout.from_checkpoint(args.rollout, komi=komi) if lam > 0 else None
    n = sl.board_size

    def make_search(seed):
        return build_mcts(
            sl,
            vn,
            fast,
            lam,
            MCTSConfig(simulations=args.sims, batch_size=args.batch, expand_threshold=args.threshold),
            seed=seed,
        )

    states = sample_states(4, n, komi, seed=5, max_moves=40)
    game = states[0].get_game()
    t_move, bot_rate = calibrate(make_search, game, states, args.sims, args.rounds)
    bot_sims = max(1, int(round(t_move * bot_rate)))
    print(
        f"calibration (same run, one core): pglab {args.sims} sims = {t_move:.3f} s/move "
        f"({args.sims / t_move:.0f} sims/s); MCTSBot {bot_rate:.0f} sims/s -> {bot_sims} sims/move",
        flush=True,
    )

    scorer = None
    if shutil.which("gnugo"):
        from pglab.go.play.gtp_client import GtpClient

        scorer = GtpClient.gnugo(level=1, board_size=n, komi=komi)
    wins = 0.0
    ours_sec = ours_moves = bot_sec = bot_moves = 0
    try:
        bar = tqdm(range(args.games), desc="pglab vs MCTSBot")
        for g in bar:
            seed = args.seed + g
            ours = Timed(MCTSAgent(make_search(seed), name=f"pglab_mcts_{args.sims}"))
            bot = MCTSBotAgent(game, bot_sims, seed)
            black, white = (ours, bot) if g % 2 == 0 else (bot, ours)
            rec = play_game(AgentPlayer(black), AgentPlayer(white), n, komi, scorer=scorer)
            ours_black = g % 2 == 0
            won = rec.result.startswith("B+") if ours_black else rec.result.startswith("W+")
            draw = not (rec.result.startswith("B+") or rec.result.startswith("W+"))
            wins += 1.0 if won else (0.5 if draw else 0.0)
            ours_sec, ours_moves = ours_sec + ours.seconds, ours_moves + ours.moves
            bot_sec, bot_moves = bot_sec + bot.seconds, bot_moves + bot.moves
            tqdm.write(
                f"game {g + 1:>2} seed {seed}: pglab {'Black' if ours_black else 'White'}, {rec.result} "
                f"({len(rec.moves)} moves, {rec.info.get('end')}, {rec.info.get('scorer')})"
                f" -> pglab {'wins' if won else ('draws' if draw else 'loses')}"
            )
            bar.set_postfix(win_rate=f"{wins / (g + 1):.2f}")
    finally:
        if scorer is not None:
            scorer.close()
    lo, hi = wilson_interval(wins, args.games)
    print(
        f"pglab MCTS (λ = {lam:g}, {args.sims} sims, batch {args.batch}, n_thr {args.threshold}) vs MCTSBot (random "
        f"rollouts, {bot_sims} sims) at equal time per move: {wins:g}/{args.games} = {wins / args.games:.2f} (Wilson "
        f"95% CI {lo:.2f} .. {hi:.2f})"
    )
    print(
        f"time per move over the games: pglab {ours_sec / max(1, ours_moves):.3f} s ({args.sims} sims), "
        f"MCTSBot {bot_sec / max(1, bot_moves):.3f} s ({bot_sims} sims)"
    )


if __name__ == "__main__":
    main()
