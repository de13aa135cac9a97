import os
import time

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")

TINY_EXECUTOR = {"PGLAB_EXECUTOR": "processes", "PGLAB_WORKERS": "2"}

SERIAL_FILES = ("test_pipeline_e2e.py", "test_kill_anywhere.py", "test_executor.py")
"""Test files that run one after another in one pytest-xdist worker (``make test`` runs ``-n 2 --dist loadfile``).

The first two share the session's ``tiny_pipeline`` run (one ``dvc repro``, not one per worker); all three
start Ray instances (the pipeline on the ray backend, ``ray_local``, a two-node cluster), and one checks every
Ray process on the machine listens on loopback: one Ray user at a time.
"""
SHARED_FILES = {name: "SERIAL_FILES" for name in SERIAL_FILES} | {
    "test_report_figures.py": "committed_sections",
    "test_report_claims.py": "committed_sections",
}
"""Test file -> the group of files that one worker runs: SERIAL_FILES, and the users of a costly session fixture
(``committed_sections``: built once, not once per worker)."""


def pytest_collection_modifyitems(config, items):
    """SERIAL_FILES first, so that their group, the longest, starts first (a stable sort: the rest keep their order)."""
    items.sort(key=lambda item: item.path.name not in SERIAL_FILES)


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_make_scheduler(config, log):
    """``--dist loadfile`` with each group of SHARED_FILES as one file: each test file runs whole in one worker
    (its module fixtures run once), the files of a group together in one.

    Every test keeps its own temporary directory, MLflow store and port; what a test computes does not depend
    on the other worker.  (xdist's own ``loadgroup`` marks do not reach pytest 9's node ids.)
    """
    if config.getvalue("dist") != "loadfile":
        return None
    from xdist.scheduler import LoadFileScheduling

    class SharedFilesTogether(LoadFileScheduling):
        def _split_scope(self, nodeid: str) -> str:
            path = super()._split_scope(nodeid)
            return SHARED_FILES.get(path.rsplit("/", 1)[-1], path)

    return SharedFilesTogether(config, log)


@pytest.fixture(autouse=True)
def _one_thread():
    torch.set_num_threads(1)
    yield


@pytest.fixture(scope="session")
def ray_local():
    """One local Ray instance (2 CPUs, loopback only) shared by the tests that need it (≈ 3 s to start)."""
    import ray

    from pglab.executor.ray_backend import init_ray

    init_ray(2)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="session")
def committed_sections():
    """Every report section built once from the committed results (read-only, shared by the report tests).

    {"tracked": pglab.report.build.load_tracked's answer, "sections": [(builder name, its section or None)],
    "audited": [(builder name, figure problems, series per axes)] for every figure drawn, audited live
    through pglab.report.figures.AUDITS before it became SVG}.
    """
    from pathlib import Path

    from pglab.plan import STAGES
    from pglab.report import figures
    from pglab.report.build import load_tracked
    from pglab.report.sections import SECTIONS

    stages = [stage for stage in STAGES if stage != "report"]
    tracked = load_tracked(Path(__file__).resolve().parents[1], stages)
    sections, audited, current = [], [], {"name": ""}

    def audit(fig):
        counts = [len(figures.data_lines(ax)) for ax in fig.axes]
        audited.append((current["name"], figures.unlabelled_axes(fig), counts))

    figures.AUDITS.append(audit)
    try:
        for build_section in SECTIONS:
            current["name"] = build_section.__name__
            sections.append((build_section.__name__, build_section(tracked)))
    finally:
        figures.AUDITS.remove(audit)
    return {"tracked": tracked, "sections": sections, "audited": audited}


@pytest.fixture(scope="session")
def tiny_pipeline(tmp_path_factory):
    """The tiny pipeline, run once with `dvc repro` on the processes backend (2 workers), in a copy.

    {"path": the copy, "env": its environment, "first": the repro's CompletedProcess, "seconds": its
    wall time}.  Shared by every test of the session: a test that changes files works on its own copy.
    """
    from repo_copy import BIN, run, tiny_copy

    dst, env = tiny_copy(tmp_path_factory.mktemp("pglab") / "repo", TINY_EXECUTOR)
    start = time.perf_counter()
    first = run([str(BIN / "dvc"), "repro"], dst, env, timeout=1800)
    return {"path": dst, "env": env, "first": first, "seconds": time.perf_counter() - start}
