"""``pglab go gtp``: the engine's GTP answers (refused commands change nothing, any input is answered),
and GNU Go playing it through the match driver. The random fuzz test is tests/test_go_gtp_fuzz.py."""

import io
import os
import sys
from pathlib import Path

import pytest

import pglab.go
from pglab.go.models.checkpoint import save_checkpoint
from pglab.go.models.features import num_planes
from pglab.go.models.networks import PolicyNet, ValueNet
from pglab.go.play.agents import AGENT_KINDS, RandomAgent, SLAgent
from pglab.go.play.gtp_client import GtpClient
from pglab.go.play.gtp_engine import (
    MAX_LINE_BYTES,
    Clock,
    GtpEngine,
    build_engine,
    build_parser,
    main,
    move_budget,
    playable_sizes,
)
from pglab.go.play.match import AgentPlayer, GtpPlayer, play_game
from pglab.go.rules.board import BLACK, WHITE
from pglab.go.search.mcts import MCTSAgent, MCTSConfig, build_mcts


def _engine_client(args, name):
    env = dict(os.environ)
    src = str(Path(pglab.go.__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH")) if p)
    return GtpClient([sys.executable, "-m", "pglab.go.play.gtp_engine", *args], timeout=60, name=name, env=env)


def _answers(engine, text):
    """The answers (without the trailing blank line) of ``engine`` to the lines of ``text``."""
    out = io.StringIO()
    engine.serve(io.StringIO(text), out)
    return out.getvalue().split("\n\n")[:-1]


def _snapshot(engine):
    """Everything a GTP command may change."""
    return (
        engine.position,
        engine.position.actions,
        engine.board_size,
        engine.komi,
        engine.clock,
        dict(engine.time_left),
        engine.quit,
    )


class _Fixed:
    """An agent that plays a fixed list of actions (to test the referee and genmove)."""

    def __init__(self, actions, name="fixed"):
        self.actions, self.name = list(actions), name

    def select_action(self, state):
        return self.actions.pop(0)


def test_engine_answers_gtp():
    engine = GtpEngine(_Fixed([7]), board_size=5, komi=0.5)
    answers = _answers(
        engine,
        "protocol_version\n7 name\nboardsize 5\nplay b C3\ngenmove w\n"
        "play b C3\nplay w A1\nknown_command genmove\nfinal_score\n# comment\nquit\n",
    )
    assert answers[:4] == ["= 2", "=7 pglab-fixed", "=", "="]
    assert answers[4] == "= C2"  # action 7 = row 1, column C
    assert answers[5] == "? illegal move"
    assert answers[6] == "="  # white again: GTP accepts consecutive moves of a colour
    assert answers[7] == "= true" and answers[8] == "= W+1.5"  # 1 - 2 stones, komi 0.5
    assert answers[9] == "=" and len(answers) == 10 and engine.quit
    assert engine.position.to_play == BLACK and len(engine.position.moves) == 3


def test_refused_komi_changes_nothing_and_the_engine_recovers():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    engine.handle("play b c3")
    before = _snapshot(engine)
    for bad in (
        "komi 1e309",
        "komi nan",
        "komi -inf",
        "komi inf",
        "komi 1_0",
        "komi 0x10",
        "komi 26",
        "komi",
        "komi 1 2",
        "komi --1",
        "komi 1e99999",
    ):
        assert engine.handle(bad).startswith("? "), bad
        assert _snapshot(engine) == before, bad
    assert engine.komi == 0.5
    assert engine.handle("final_score") == "= B+24.5\n\n"
    assert engine.handle("komi -6.5") == "=\n\n" and engine.komi == -6.5
    assert engine.handle("undo") == "=\n\n" and engine.position.moves == ()
    assert engine.handle("boardsize 7") == "=\n\n" and engine.board_size == 7
    assert engine.handle("clear_board") == "=\n\n"
    assert engine.handle("final_score") == "= B+6.5\n\n"


def test_every_refused_command_leaves_the_engine_as_it_was():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    for line in ("play b c3", "play w d4", "time_settings 60 10 5"):
        assert engine.handle(line) == "=\n\n"
    before = _snapshot(engine)
    bad = [
        "play b c3",
        "play b z9",
        "play b i3",
        "play b a0",
        "play b f1",
        "play x c2",
        "play b",
        "play b c2 c1",
        "play",
        "genmove",
        "genmove x",
        "genmove b w",
        "boardsize 1",
        "boardsize 20",
        "boardsize 5.0",
        "boardsize -5",
        "boardsize 99999999999999",
        "boardsize",
        "clear_board now",
        "undo 2",
        "komi nan",
        "time_settings 1 2",
        "time_settings -1 0 0",
        "time_settings nan 1 1",
        "time_left b 10",
        "time_left b -1 0",
        "time_left q 1 1",
        "final_status_list",
        "final_status_list maybe",
        "known_command",
        "frobnicate",
        "12",
        "quit now",
        "showboard please",
        "play b c2 extra",
        "7 play w",
    ]
    for line in bad:
        answer = engine.handle(line)
        assert answer.startswith("?"), (line, answer)
        assert _snapshot(engine) == before, line
    assert engine.handle("12") == "?12 missing command\n\n"
    assert engine.handle("7 play w") == "?7 syntax error: usage: play <color> <vertex>\n\n"


def test_consecutive_moves_passes_and_undo():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    history = [_snapshot(engine)]
    lines = [
        "play b c3",
        "play b d4",
        "play w pass",
        "play b pass",
        "play w pass",
        "play b pass",
        "play b e5",
        "play w b2",
        "play w b3",
        "play black pass",
        "play WHITE pass",
        "play b a1",
    ]
    for line in lines:
        assert engine.handle(line) == "=\n\n", line
        history.append(_snapshot(engine))
    moves = engine.position.moves
    assert len(moves) == len(lines) and engine.position.to_play == WHITE
    actions = engine.position.actions
    assert all(not (a == b == 25) for a, b in zip(actions, actions[1:]))  # never two passes in a row
    assert not engine.state.is_terminal()
    board = engine.position.board()
    assert board[2, 2] == board[3, 3] == board[4, 4] == board[0, 0] == BLACK and board[1, 1] == board[2, 1] == WHITE
    for expected in reversed(history[:-1]):
        assert engine.handle("undo") == "=\n\n"
        assert _snapshot(engine) == expected
        assert engine.state.history() == list(engine.position.actions)
    assert engine.handle("undo") == "? cannot undo\n\n"


def test_consecutive_moves_set_the_colour_to_move():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    assert engine.handle("play w c3") == "=\n\n" and engine.position.to_play == BLACK
    assert engine.handle("play w d3") == "=\n\n" and engine.position.to_play == BLACK
    assert "black to play" in engine.handle("showboard")
    answer = engine.handle("genmove b")
    assert answer.startswith("= ") and engine.position.to_play == WHITE
    assert engine.position.moves[-1][0] == BLACK


def test_superko_and_the_move_limit_are_refused():
    engine = GtpEngine(RandomAgent(0), board_size=3, komi=0.5)
    for vertex, color in zip(["b1", "b2", "a2", "c2", "c1", "a1"], "bwbwbw"):
        assert engine.handle(f"play {color} {vertex}") == "=\n\n"
    before = _snapshot(engine)
    assert engine.handle("play b b1") == "? illegal move (it repeats an earlier board: positional superko)\n\n"
    assert _snapshot(engine) == before
    fixed = GtpEngine(_Fixed([1]), board_size=3, komi=0.5)  # the agent wants B1 there too
    for move in engine.position.moves:
        fixed.position = fixed.position.play(*move)
    assert fixed.handle("genmove b") == "= pass\n\n"

    small = GtpEngine(RandomAgent(0), board_size=2, komi=0.5)
    for line in ("play b a1", "play b b1", "play b a2", "play w b2", "play b a1"):
        assert small.handle(line) == "=\n\n"
    before = _snapshot(small)
    assert "limit of 8 actions" in small.handle("play w b1")
    assert "limit of 8 actions" in small.handle("genmove b")
    assert _snapshot(small) == before


def test_kgs_genmove_cleanup_captures_instead_of_passing():
    engine = GtpEngine(_Fixed([25, 25]), board_size=5, komi=0.5)
    for line in ("play w c3", "play b c2", "play b b3", "play b d3"):
        assert engine.handle(line) == "=\n\n"
    assert engine.handle("reg_genmove b") == "= pass\n\n" and len(engine.position.moves) == 4
    assert engine.handle("kgs-genmove_cleanup b") == "= C4\n\n"
    assert engine.position.board()[2, 2] == 0 and engine.position.moves[-1] == (BLACK, 17)


def test_final_score_and_status_list():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    for line in ("play b c3", "play b c4", "play w a1"):
        engine.handle(line)
    assert engine.handle("final_status_list alive") == "= A1\nC3 C4\n\n"
    assert engine.handle("final_status_list dead") == "=\n\n"
    assert engine.handle("final_status_list seki") == "=\n\n"
    assert engine.handle("final_score") == "= B+0.5\n\n"  # 2 - 1 stones, no territory, komi 0.5


def test_time_is_stored_and_used_only_with_use_time():
    class _Config:
        max_seconds = 0.0

    class _Search:
        config = _Config()

    class _Timed:
        name = "timed"

        def __init__(self):
            self.mcts, self.seen = _Search(), []

        def select_action(self, state):
            self.seen.append(self.mcts.config.max_seconds)
            return 25

    agent = _Timed()
    plain = GtpEngine(agent, board_size=5)
    assert plain.handle("time_settings 300 30 5") == "=\n\n" and plain.clock == Clock(300.0, 30.0, 5)
    assert plain.handle("time_left b 20 3") == "=\n\n" and plain.time_left == {BLACK: (20.0, 3)}
    plain.handle("genmove b")
    assert agent.seen == [0.0]
    timed = GtpEngine(agent, board_size=5, use_time=True)
    timed.handle("genmove b")  # no time settings: no cap
    timed.handle("time_settings 300 30 5")
    timed.handle("time_left w 20 4")  # byo-yomi: 20 s for 4 stones
    timed.handle("genmove w")
    assert agent.seen[1] == 0.0 and agent.seen[2] == pytest.approx(0.8 * 5 - 0.05)
    assert agent.mcts.config.max_seconds == 0.0  # restored after the move
    assert move_budget(Clock(0, 10, 0), None, 30) is None  # byo-yomi without stones: no limit
    assert move_budget(Clock(600, 0, 0), (300.0, 0), 30) == pytest.approx(0.8 * 10 - 0.05)


def test_boardsize_refuses_a_size_the_network_cannot_play(tmp_path, capsys):
    net = PolicyNet(board_size=5, in_planes=num_planes(), filters=4, layers=2)
    agent = SLAgent(net)
    assert playable_sizes(agent) == {5} and playable_sizes(RandomAgent(0)) is None
    engine = GtpEngine(agent, board_size=5, komi=0.5)
    engine.handle("play b c3")
    before = _snapshot(engine)
    assert engine.handle("boardsize 7") == "? unacceptable size\n\n"
    assert _snapshot(engine) == before
    assert engine.handle("genmove w").startswith("= ")
    assert engine.handle("boardsize 5") == "=\n\n" and engine.position.moves == ()
    with pytest.raises(ValueError, match="5x5"):
        GtpEngine(agent, board_size=7)
    ckpt = save_checkpoint(tmp_path / "sl.pt", net)
    assert main(["--agent", "sl", "--checkpoint", str(ckpt), "--board-size", "7"]) == 2
    assert "7x7" in capsys.readouterr().err
    args = build_parser().parse_args(["--agent", "sl", "--checkpoint", str(ckpt)])
    assert build_engine(args).board_size == 5  # the default: the network's size
    assert main(["--agent", "random", "--board-size", "0"]) == 2
    assert "sizes are 2 to 19" in capsys.readouterr().err
    assert main(["--agent", "random", "--komi", "nan"]) == 2
    assert "komi" in capsys.readouterr().err
    search = MCTSAgent(
        build_mcts(
            net,
            ValueNet(board_size=5, in_planes=num_planes(), filters=4, layers=2, hidden=8),
            None,
            0.0,
            MCTSConfig(simulations=4, batch_size=2),
        )
    )
    assert playable_sizes(search) == {5}
    mixed = MCTSAgent(
        build_mcts(net, ValueNet(board_size=7, in_planes=num_planes(), filters=4, layers=2, hidden=8), None, 0.0)
    )
    assert playable_sizes(mixed) == frozenset()  # no size suits both networks
    with pytest.raises(ValueError, match="different sizes"):
        GtpEngine(mixed, board_size=5)
    big_komi = GtpEngine(RandomAgent(0), board_size=9, komi=50)
    assert big_komi.handle("boardsize 5").startswith("? unacceptable size (komi 50")
    assert big_komi.board_size == 9


def test_input_hygiene():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    assert engine.handle("") is None and engine.handle("   ") is None and engine.handle("# play b c3") is None
    assert engine.handle("\tname\r") == "= pglab-random\n\n"
    assert engine.handle("3\tname # a comment") == "=3 pglab-random\n\n"
    assert engine.handle("na\x00me") == "= pglab-random\n\n"  # control characters are dropped
    assert engine.handle(b"\xff\xfename") == "? unknown command\n\n"
    assert engine.handle("nam\u00e9").startswith("? unknown command")
    assert engine.handle("play b \u00c13").startswith("? syntax error")
    assert engine.handle("play b A\u0661") == "? syntax error: invalid vertex 'A\\u0661'\n\n"  # not a 1
    answer = engine.handle("play b " + "x" * 5000)
    assert answer.startswith("? syntax error") and len(answer) < 300
    for answer in (engine.handle("list_commands"), engine.handle("showboard")):
        assert "\n\n" not in answer[:-2] and answer.isascii()


def test_serve_survives_huge_lines_and_binary_input():
    engine = GtpEngine(RandomAgent(0), board_size=5, komi=0.5)
    stream = (
        b"1 name\n"
        + b"5 play b "
        + b"c" * 10_000_000
        + b"\n"
        + b"# "
        + b"z" * 200_000
        + b"\n"
        + bytes(range(256))
        + b"\n"
        + b"\x00\xff\xfe\x80\n"
        + b"\r\n"
        + b"2 play b c3\r\n"
        + b"x" * 70_000
        + b"\n"
        + b"3 showboard\n4 quit\nname\n"
    )
    out = io.StringIO()
    engine.serve(io.BytesIO(stream), out)
    answers = out.getvalue().split("\n\n")[:-1]
    assert answers[0] == "=1 pglab-random"
    assert answers[1] == f"?5 line too long (more than {MAX_LINE_BYTES} bytes)"
    assert answers[2].startswith("? ") and answers[3].startswith("? ")  # the binary lines
    assert answers[4] == "=2" and answers[5].startswith("? line too long")
    assert answers[6].startswith("=3\n") and answers[7] == "=4" and len(answers) == 8
    assert engine.position.moves == ((BLACK, 12),) and engine.quit


def test_known_command_and_list_commands():
    engine = GtpEngine(RandomAgent(0), board_size=5)
    listed = engine.handle("list_commands")[2:-2].split("\n")
    required = {
        "protocol_version",
        "name",
        "version",
        "known_command",
        "list_commands",
        "quit",
        "boardsize",
        "clear_board",
        "komi",
        "play",
        "genmove",
        "undo",
        "showboard",
        "final_score",
        "final_status_list",
        "time_settings",
        "time_left",
        "kgs-genmove_cleanup",
    }
    assert required <= set(listed)
    for name in listed:
        assert engine.handle(f"known_command {name}") == "= true\n\n"
    assert engine.handle("known_command frobnicate") == "= false\n\n"


def test_go_help_lists_every_agent(capsys):
    from pglab.cli import main as cli_main

    with pytest.raises(SystemExit, match="^0$"):  # --help exits 0
        cli_main(["go", "--help"])
    text = capsys.readouterr().out
    for kind in AGENT_KINDS:
        assert kind in text, kind


def test_main_reports_bad_checkpoint(tmp_path, capsys):
    bad = tmp_path / "broken.pt"
    bad.write_bytes(b"garbage")
    assert main(["--agent", "sl", "--checkpoint", str(bad)]) == 2
    assert "broken.pt" in capsys.readouterr().err
    assert main(["--help"]) == 0
    assert "--checkpoint" in capsys.readouterr().out
    assert main(["--agent", "nope"]) == 2


@pytest.mark.slow  # a game of GNU Go against the engine
@pytest.mark.gnugo
def test_gnugo_plays_the_engine_through_the_match_driver(tmp_path):
    net = PolicyNet(board_size=5, in_planes=num_planes(), filters=4, layers=2)
    ckpt = save_checkpoint(tmp_path / "sl.pt", net)
    gnugo = GtpClient.gnugo(level=1, seed=3, board_size=5, komi=0.5)
    ours = _engine_client(["--agent", "sl", "--checkpoint", str(ckpt), "--board-size", "5"], "pglab-sl")
    try:
        record = play_game(GtpPlayer(ours), GtpPlayer(gnugo), board_size=5, komi=0.5, scorer=gnugo)
        assert record.result and record.winner != 0, record
        assert record.black == "pglab-sl" and len(record.moves) >= 2
        assert "illegal" not in record.info["end"] and "failed" not in record.info["end"]
    finally:
        ours.close()
        gnugo.close()


@pytest.mark.gnugo
def test_agent_player_against_gnugo_tromp_taylor():
    gnugo = GtpClient.gnugo(level=1, seed=4, board_size=5, komi=0.5)
    try:
        record = play_game(GtpPlayer(gnugo), AgentPlayer(RandomAgent(1)), board_size=5, komi=0.5)
    finally:
        gnugo.close()
    assert record.info["end"] in ("passes", "length limit", "resign")
    if record.info["end"] == "resign":
        assert record.result in ("B+R", "W+R")
    else:  # scored by Tromp-Taylor on the final board: the result is its area score, margin included
        from pglab.go.rules.board import area_score, board_from_state, make_game, result_string, state_from_moves

        final = state_from_moves(make_game(5, 0.5), record.moves)
        assert record.result == result_string(area_score(board_from_state(final, 5), 0.5))
        assert record.info["scorer"] == "tromp-taylor"


def test_referee_forfeits_illegal_move_and_keeps_record():
    black = AgentPlayer(_Fixed([12, 13], "b"))
    white = AgentPlayer(_Fixed([12], "w"))  # 12 is occupied
    record = play_game(black, white, board_size=5, komi=0.5)
    assert record.result == "B+F" and record.moves == [12]
    assert "illegal move C3 by w" in record.info["end"]


def test_referee_scores_two_passes_by_tromp_taylor():
    record = play_game(AgentPlayer(_Fixed([12, 25])), AgentPlayer(_Fixed([25])), board_size=5, komi=0.5)
    assert record.moves == [12, 25, 25] and record.result == "B+24.5"
    assert record.info == {"end": "passes", "scorer": "tromp-taylor"}


def test_wilson_interval():
    from pglab.go.play.match import wilson_interval

    lo, hi = wilson_interval(10, 20)
    assert lo == pytest.approx(0.299, abs=1e-3) and hi == pytest.approx(0.701, abs=1e-3)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0


# ------------------------------------------------------------------ the background build
def test_protocol_commands_are_answered_before_the_agent_is_built_and_genmove_waits_for_it():
    import threading

    from pglab.go.play.gtp_engine import AgentLoader

    release = threading.Event()
    net = PolicyNet(board_size=5, in_planes=num_planes(), filters=4, layers=2)

    def build():
        release.wait()  # the build is held until the protocol commands are answered
        return SLAgent(net), 5

    engine = GtpEngine(AgentLoader(build, "sl"), board_size=None, komi=0.5)
    assert engine.handle("1 name") == "=1 pglab-sl\n\n" and engine.handle("protocol_version") == "= 2\n\n"
    assert engine.handle("time_settings 60 5 1") == "=\n\n" and engine.handle("known_command genmove") == "= true\n\n"
    assert not engine.agent_ready  # answered while the build is still held
    release.set()
    move = engine.handle("genmove b")
    assert engine.agent_ready and engine.board_size == 5  # the built network's size
    assert move.startswith("= ") and engine.position.moves and engine.position.moves[-1][1] < 5 * 5 + 1


def test_a_failed_background_build_is_a_gtp_error_for_each_command_that_needs_the_agent():
    import io as text_io

    from pglab.go.play.gtp_engine import AgentLoader

    def build():
        raise RuntimeError("the checkpoint vanished")

    stderr = text_io.StringIO()
    engine = GtpEngine(AgentLoader(build, "sl", stderr), board_size=None, komi=7.5)
    assert engine.handle("name") == "= pglab-sl\n\n"
    for command in ("genmove b", "boardsize 9", "play b c3"):
        answer = engine.handle(command)
        assert answer.startswith("? the agent could not be built: RuntimeError: the checkpoint vanished"), answer
    assert stderr.getvalue().count("\n") == 1 and "the checkpoint vanished" in stderr.getvalue()
    assert engine.handle("quit") == "=\n\n" and engine.quit
