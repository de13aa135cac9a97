"""p_rho and p_sigma against GNU Go, each game scored two ways: what dead-stone removal takes from each policy.

    python benchmarks/go_scoring_gap.py [--sgf-dir data/go/eval/sgf] [--opponent gnugo_l1] [--agents rl sl]

Reads go_eval's SGF records (a finished run's ``data/go/eval/sgf``), and for each agent's games against
``--opponent`` prints, from the agent's side: its wins and mean margin as GNU Go scored the game (dead
stones removed, the tournament's referee) and as Tromp-Taylor scores the final board (every stone
counted: the rule go_rl's self-play rewards), the paired gap between the two with its 95% t interval,
the agent's stones captured per game and its board moves after the opponent's first pass
(``pglab.go.play.scoring_gap``). A measurement of the committed games, not of speed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pglab.go.play.scoring_gap import scoring_gap
from pglab.go.rules.sgf import read_sgf

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sgf-dir", type=Path, default=ROOT / "data/go/eval/sgf", help="go_eval's SGF records")
    parser.add_argument("--opponent", default="gnugo_l1", help="the outside opponent's entrant name")
    parser.add_argument("--agents", nargs="+", default=["rl", "sl"], help="entrant names to score")
    args = parser.parse_args(argv)
    files = sorted(args.sgf_dir.glob("*.sgf"))
    if not files:
        parser.error(f"{args.sgf_dir}: no SGF records (run go_eval first: dvc repro go_eval)")
    records = [read_sgf(path) for path in files]
    print(f"{len(records)} games in {args.sgf_dir}; each agent's games against {args.opponent}, from its side:")
    header = (
        f"{'agent':6s} {'games':>5s} {'wins GNU Go':>11s} {'wins T-T':>8s} {'margin GNU Go':>13s} "
        f"{'margin T-T':>10s} {'gap T-T - GNU Go [95%]':>24s} {'captured':>8s} {'after pass':>10s}"
    )
    print(header)
    for agent in args.agents:
        row = scoring_gap(records, agent, args.opponent)
        gap = row["gap"]
        print(
            f"{agent:6s} {row['games']:5d} {row['wins_referee']:11d} {row['wins_tromp_taylor']:8d} "
            f"{row['margin_referee']:+13.1f} {row['margin_tromp_taylor']:+10.1f} "
            f"{gap['value']:+8.1f} [{gap['lo']:+6.1f}, {gap['hi']:+6.1f}] "
            f"{row['captured_per_game']:8.1f} {row['moves_after_opponent_passed_per_game']:10.1f}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
