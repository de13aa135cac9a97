"""Serve any agent as a GTP engine on stdin/stdout (``pglab go gtp``).

GNU Go, GoGui or Sabaki can play it. Supported commands: protocol_version,
name, version, known_command, list_commands, quit, boardsize, clear_board,
komi, play, genmove, undo, showboard, final_score (Tromp-Taylor on the board
as it stands). Colors must alternate (OpenSpiel's rules engine has no
out-of-turn moves): a ``play`` of the wrong color is answered with an error.
"""
from __future__ import annotations

import argparse
import sys
from typing import TextIO

from .agents import AGENT_KINDS, Agent, make_agent
from .board import (action_to_gtp, area_score, board_from_state, board_to_ascii, check_board_size,
                    color_of_player, color_to_gtp, gtp_to_action, make_game, parse_color,
                    result_string)

COMMANDS = ("protocol_version", "name", "version", "known_command", "list_commands", "quit",
            "boardsize", "clear_board", "komi", "play", "genmove", "undo", "showboard", "final_score")


class GtpEngine:
    """GTP state machine around an agent; ``handle(line)`` returns the full answer text."""

    def __init__(self, agent: Agent, board_size: int = 9, komi: float = 7.5, name: str | None = None):
        self.agent = agent
        self.name = name or f"pglab-{agent.name}"
        self.board_size = check_board_size(board_size)
        self.komi = float(komi)
        self.quit = False
        self._reset()

    def _reset(self, moves: list[int] | None = None) -> None:
        self.game = make_game(self.board_size, self.komi)
        self.state = self.game.new_initial_state()
        for a in moves or []:
            self.state.apply_action(a)

    def handle(self, line: str) -> str | None:
        """Answer one GTP line ('=id text\\n\\n' or '?id error\\n\\n'); None for blank/comment lines."""
        line = line.split("#", 1)[0].strip()
        if not line:
            return None
        words = line.split()
        cmd_id = ""
        if words[0].isdigit():
            cmd_id, words = words[0], words[1:]
            if not words:
                return f"?{cmd_id} missing command\n\n"
        cmd, args = words[0].lower(), words[1:]
        try:
            return f"={cmd_id} {self._dispatch(cmd, args)}".rstrip(" ") + "\n\n"
        except ValueError as err:
            return f"?{cmd_id} {err}\n\n"

    def _dispatch(self, cmd: str, args: list[str]) -> str:
        if cmd == "protocol_version":
            return "2"
        if cmd == "name":
            return self.name
        if cmd == "version":
            return "0.1"
        if cmd == "known_command":
            return "true" if args and args[0] in COMMANDS else "false"
        if cmd == "list_commands":
            return "\n".join(COMMANDS)
        if cmd == "quit":
            self.quit = True
            return ""
        if cmd == "boardsize":
            size = self._int(args, "boardsize")
            try:
                self.board_size = check_board_size(size)
            except ValueError:
                raise ValueError("unacceptable size") from None
            self._reset()
            return ""
        if cmd == "clear_board":
            self._reset()
            return ""
        if cmd == "komi":
            try:
                self.komi = float(args[0])
            except (IndexError, ValueError):
                raise ValueError("syntax error: komi needs a number") from None
            self._reset(self.state.history())
            return ""
        if cmd == "play":
            if len(args) < 2:
                raise ValueError("syntax error: play needs a color and a vertex")
            self._play(parse_color(args[0]), gtp_to_action(args[1], self.board_size))
            return ""
        if cmd == "genmove":
            if not args:
                raise ValueError("syntax error: genmove needs a color")
            return self._genmove(parse_color(args[0]))
        if cmd == "undo":
            history = self.state.history()
            if not history:
                raise ValueError("cannot undo")
            self._reset(history[:-1])
            return ""
        if cmd == "showboard":
            return "\n" + board_to_ascii(board_from_state(self.state, self.board_size))
        if cmd == "final_score":
            return result_string(area_score(board_from_state(self.state, self.board_size), self.komi))
        raise ValueError("unknown command")

    @staticmethod
    def _int(args: list[str], cmd: str) -> int:
        try:
            return int(args[0])
        except (IndexError, ValueError):
            raise ValueError(f"syntax error: {cmd} needs an integer") from None

    def _check_turn(self, color: int) -> None:
        if self.state.is_terminal():
            raise ValueError("the game is over")
        if color_of_player(self.state.current_player()) != color:
            raise ValueError(f"out-of-turn move: {color_to_gtp(-color)} is to play")

    def _play(self, color: int, action: int) -> None:
        self._check_turn(color)
        if action not in self.state.legal_actions():
            raise ValueError("illegal move")
        self.state.apply_action(action)

    def _genmove(self, color: int) -> str:
        self._check_turn(color)
        action = int(self.agent.select_action(self.state.clone()))
        if action not in self.state.legal_actions():
            raise ValueError(f"agent chose an illegal move {action_to_gtp(action, self.board_size)}")
        self.state.apply_action(action)
        return action_to_gtp(action, self.board_size)

    def serve(self, stdin: TextIO, stdout: TextIO) -> None:
        for line in stdin:
            answer = self.handle(line)
            if answer is not None:
                stdout.write(answer)
                stdout.flush()
            if self.quit:
                return


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pglab go gtp", description="Serve a pglab Go agent over GTP on stdin/stdout.")
    parser.add_argument("--agent", choices=AGENT_KINDS, default="sl", help="which policy plays (default: sl)")
    parser.add_argument("--checkpoint", help="checkpoint file for the sl / rollout agents")
    parser.add_argument("--board-size", type=int, default=9, help="initial board size (default: 9)")
    parser.add_argument("--komi", type=float, default=7.5, help="initial komi (default: 7.5)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the agent's sampling (default: 0)")
    parser.add_argument("--sample", action="store_true", help="sample moves instead of playing the policy's argmax")
    mcts = parser.add_argument_group("mcts agent (PUCT search with the --checkpoint policy as priors)")
    mcts.add_argument("--value-checkpoint", help="value network v_theta (needed if --lam < 1)")
    mcts.add_argument("--rollout-checkpoint", help="rollout policy p_pi, e.g. data/go/rollout/rollout_policy.pt "
                      "from stage go_rollout (needed if --lam > 0)")
    mcts.add_argument("--lam", type=float, default=0.5, help="leaf value (1 - lam) v + lam z (default: 0.5)")
    mcts.add_argument("--simulations", type=int, default=200, help="simulations per move (default: 200)")
    mcts.add_argument("--c-puct", type=float, default=5.0, help="PUCT exploration constant (default: 5)")
    mcts.add_argument("--batch-size", type=int, default=8, help="leaves per network call (default: 8)")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``pglab go gtp``: serve until ``quit`` or end of input.

    Returns 0 (also after --help), or 2 for a bad argument or checkpoint.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exit_:  # argparse exits on --help and on errors
        return int(exit_.code or 0)
    import torch

    torch.set_num_threads(1)  # batch-1 inference: extra threads only add latency
    try:
        greedy = None if args.agent == "random" else not args.sample
        extra = {}
        if args.agent == "mcts":
            extra = dict(value_checkpoint=args.value_checkpoint, rollout_checkpoint=args.rollout_checkpoint,
                         lam=args.lam, simulations=args.simulations, c_puct=args.c_puct, batch_size=args.batch_size)
        agent = make_agent(args.agent, args.checkpoint, seed=args.seed, greedy=greedy, **extra)
        engine = GtpEngine(agent, args.board_size, args.komi)
    except ValueError as err:
        print(f"pglab go gtp: error: {err}", file=sys.stderr)
        return 2
    engine.serve(sys.stdin, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
