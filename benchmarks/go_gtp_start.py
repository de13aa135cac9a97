"""Start time of ``pglab go gtp --agent mcts``: to its first answer and to its first ``genmove``, two starts.

    python benchmarks/go_gtp_start.py [--params params.yaml] [--starts 2]

Starts the engine as a user does (``python -m pglab.cli go gtp --agent mcts
--params PARAMS``, a subprocess) ``--starts`` times in a row and sends
``name`` at once, then ``boardsize 9``, ``clear_board`` and ``genmove b``.
Printed per start: the wall seconds from the launch to the answer of
``name`` and to the answer of ``genmove``, and the engine's CPU seconds
(its own process, read from /proc) at those two answers. The first start
may compile numba's kernels into its on-disk cache; later starts reuse it.
The reference beside them is a plain ``python -c "import torch"``
(wall and CPU of the child), the floor of any start that imports torch
before answering.

Run it where go_eval's checkpoints exist (after ``dvc repro``), or point
``--params`` at a checkout that has them (they are only read).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time

TICKS = os.sysconf("SC_CLK_TCK")


def process_cpu(pid: int) -> float:
    """CPU seconds (user + system) of a running process, from /proc/<pid>/stat."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def answer(proc: subprocess.Popen, command: str) -> str:
    """Send one GTP command and read its answer (up to the blank line)."""
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write(command + "\n")
    proc.stdin.flush()
    lines = []
    while True:
        line = proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the engine closed its output after {command!r}")
        if not line.strip():
            if lines:
                return "".join(lines).strip()
            continue
        lines.append(line)


def one_start(params: str) -> dict:
    argv = [sys.executable, "-m", "pglab.cli", "go", "gtp", "--agent", "mcts", "--params", params]
    launched = time.perf_counter()
    proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        name = answer(proc, "name")
        first = (time.perf_counter() - launched, process_cpu(proc.pid))
        answer(proc, "boardsize 9")
        answer(proc, "clear_board")
        move = answer(proc, "genmove b")
        genmove = (time.perf_counter() - launched, process_cpu(proc.pid))
        answer(proc, "quit")
    finally:
        proc.wait(timeout=60)
    if not (name.startswith("=") and move.startswith("= ")):
        raise RuntimeError(f"unexpected answers: {name!r}, {move!r}")
    return {"first_wall": first[0], "first_cpu": first[1], "genmove_wall": genmove[0], "genmove_cpu": genmove[1]}


def import_torch() -> tuple[float, float]:
    """Wall and CPU seconds of a child process that only imports torch."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    launched = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import torch"], check=True)
    wall = time.perf_counter() - launched
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--starts", type=int, default=2)
    args = parser.parse_args()
    print(f"{'start':<22} {'name wall s':>11} {'name CPU s':>10} {'genmove wall s':>14} {'genmove CPU s':>13}")
    for k in range(args.starts):
        row = one_start(args.params)
        print(
            f"{'engine, start ' + str(k + 1):<22} {row['first_wall']:>11.2f} {row['first_cpu']:>10.2f} "
            f"{row['genmove_wall']:>14.2f} {row['genmove_cpu']:>13.2f}"
        )
    wall, cpu = import_torch()
    print(f"{'python -c import torch':<22} {wall:>11.2f} {cpu:>10.2f} {'':>14} {'':>13}")


if __name__ == "__main__":
    main()
