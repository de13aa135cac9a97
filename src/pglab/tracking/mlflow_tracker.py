"""The one module that talks to MLflow.

- Store: ``sqlite:///<repo>/mlflow.db`` unless ``MLFLOW_TRACKING_URI`` is set;
  artifacts of the local store under ``<repo>/mlartifacts/``.
- One experiment per stage family, a parent run per stage execution and child
  runs per unit of work (env, estimator, budget, seed, ...), all with the same
  metric names so the UI compares them side by side.
- Tags on every run: git commit, dirty flag, DVC stage, params hash, profile,
  and the DVC experiment's name when ``dvc exp run`` set one (``DVC_EXP_NAME``).
- Experiments are marked as model-training ones (``mlflow.experimentKind``), so
  MLflow 3's UI opens on their runs, not on its GenAI view, and carry a
  one-paragraph description (``mlflow.note.content``, from
  :mod:`pglab.tracking.experiment_notes`).
- Trained networks are logged as MLflow models and registered
  (:meth:`StageTracker.register_network`, :mod:`pglab.tracking.model_registry`).
- Metrics are buffered and sent with ``log_batch`` (≤ 1000 a call): one
  ``log_metric`` costs ~5 ms on this store.
- A run never stays RUNNING: errors and SIGTERM end it FAILED / KILLED, and a
  new execution of a stage marks RUNNING runs of dead processes KILLED.
- sqlite "database is locked" (two experiments at once) is retried, and a new
  store's tables are created by one process at a time, as a copy of MLflow's
  empty schema built once per MLflow version (:mod:`pglab.tracking.store_template`).
- A tracking server (``MLFLOW_TRACKING_URI=http://...``) that stops answering
  ends the stage after ~10 s (bounded retries, :data:`HTTP_DEFAULTS`) with one
  :class:`TrackingError` naming the URI; the stage's files and stored units stay.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import time
from collections.abc import Callable, Iterable, Mapping
from contextlib import ExitStack, contextmanager
from functools import partial
from pathlib import Path
from types import FrameType
from typing import Any, TypeVar

from pglab.tracking.experiment_notes import NOTE_TAG, NOTES
from pglab.tracking.provenance import git_commit, git_dirty
from pglab.tracking.store_template import seed_new_store

T = TypeVar("T")

TAG_STAGE = "pglab.dvc_stage"
TAG_DVC_EXP = "pglab.dvc_exp"
EXPERIMENT_KIND = ("mlflow.experimentKind", "custom_model_development")
TAG_PID = "pglab.pid"
TAG_HOST = "pglab.host"
MAX_BATCH = 1000


def store_root(root: Path) -> Path:
    """The repository whose mlflow.db holds the runs.

    ``dvc exp run --temp`` / ``--queue`` run stages in a throw-away copy under
    ``<repo>/.dvc/tmp/exps/``; their runs belong in the real repository's store.
    """
    text = str(Path(root).resolve())
    marker = "/.dvc/tmp/exps/"
    return Path(text.split(marker)[0]) if marker in text else Path(root)


def tracking_uri(root: Path) -> str:
    return os.environ.get("MLFLOW_TRACKING_URI") or f"sqlite:///{(store_root(root) / 'mlflow.db').resolve()}"


def _retry(fn: Callable[[], T], attempts: int = 8) -> T:
    """Retry an MLflow call while sqlite reports a lock held by another process."""
    delay = 0.2
    for i in range(attempts):
        try:
            return fn()
        except Exception as e:  # MLflow wraps sqlite errors in its own exception types
            if "locked" not in str(e).lower() or i == attempts - 1:
                raise
            time.sleep(delay)
            delay *= 2
    raise AssertionError("unreachable")


HTTP_DEFAULTS = {
    "MLFLOW_HTTP_REQUEST_MAX_RETRIES": "3",
    "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
    "MLFLOW_HTTP_REQUEST_TIMEOUT": "30",
}
"""How long a stage waits for a tracking server that does not answer, unless these variables are set.

MLflow's own defaults (7 retries, backoff factor 2, 120 s a request) keep a
stage waiting ~4 minutes per call; with these, urllib3 sleeps 0, 2 and 4 s
(+ up to 1 s jitter each) between 4 tries, so a server gone away stops the
stage after ~10 s with one error (:func:`_server_gone`).
"""


def _is_server(uri: str) -> bool:
    return uri.startswith(("http://", "https://"))


def _shown(uri: str) -> str:
    """The URI without user:password (never print credentials in an error)."""
    return re.sub(r"//[^/@]*@", "//", uri)


def _unreachable(error: BaseException) -> bool:
    """The server did not answer: connection refused or reset, timeouts, 5xx answers after every retry.

    MLflow's REST client reports all of them as ``API request to <url> failed
    with (timeout) exception ...`` (an MlflowException); an answer the server
    gave (a refused request, a missing run) is another message, and a bug.
    """
    import requests

    seen: BaseException | None = error
    while seen is not None:
        if isinstance(seen, (requests.exceptions.ConnectionError, requests.exceptions.Timeout)):
            return True
        if str(seen).startswith("API request to "):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


REASONS = (
    ("refused", "connection refused"),
    ("reset", "connection reset"),
    ("timed out", "timed out"),
    ("timeout", "timed out"),
    ("Name or service not known", "unknown host"),
    ("Remote end closed", "the server closed the connection"),
    ("too many 5", "server errors"),
    ("Max retries exceeded", "no answer"),
)


def _server_gone(uri: str, error: BaseException) -> TrackingError:
    text = str(error)
    reason = next((short for pattern, short in REASONS if pattern in text), type(error).__name__)
    tries = int(os.environ.get("MLFLOW_HTTP_REQUEST_MAX_RETRIES", HTTP_DEFAULTS["MLFLOW_HTTP_REQUEST_MAX_RETRIES"])) + 1
    return TrackingError(
        f"the MLflow tracking server at {_shown(uri)} does not answer "
        f"({reason}, {tries} {'try' if tries == 1 else 'tries'}): the stage stopped. "
        "Its local outputs are kept (every file is written whole, metrics last) and the units finished so far stay "
        "in its unit store: rerun it when the server is back, or with MLFLOW_TRACKING_URI unset (the local store), "
        "and it reuses them."
    )


def _send(uri: str, fn: Callable[[], T]) -> T:
    """An MLflow call: sqlite locks retried, a tracking server that stopped answering as one TrackingError."""
    try:
        return _retry(fn)
    except TrackingError:
        raise
    except Exception as e:
        if _is_server(uri) and _unreachable(e):
            raise _server_gone(uri, e) from None  # the error says it all: no chained traceback of retries
        raise


@contextmanager
def _environ(values: Mapping[str, str], override: bool):
    """Set environment variables (only the unset ones unless ``override``) for the block; restore them after.

    MLflow reads its ``MLFLOW_HTTP_*`` variables on every request.
    """
    saved = {name: os.environ.get(name) for name in values}
    for name, value in values.items():
        if override or saved[name] is None:
            os.environ[name] = value
    try:
        yield
    finally:
        for name, previous in saved.items():
            if previous is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = previous


def _artifact_location(uri: str, experiment: str) -> str | None:
    """Artifacts of a local sqlite store go to ``mlartifacts/`` beside the database file.

    MLflow would otherwise put them under ``./mlruns`` of whatever directory the
    process runs in; a server (http...) chooses its own artifact root.
    """
    if not uri.startswith("sqlite:///"):
        return None
    db_file = Path(uri.removeprefix("sqlite:///")).resolve()
    return (db_file.parent / "mlartifacts" / experiment).as_uri()


class TrackingError(RuntimeError):
    """The MLflow store cannot be used as it is (damaged, or another checkout's): the message says what to do."""


def _store_file(uri: str) -> Path | None:
    return Path(uri.removeprefix("sqlite:///")).resolve() if uri.startswith("sqlite:///") else None


def _check_artifact_location(uri: str, experiment: str, location: str) -> None:
    """Refuse a local store whose artifacts live in another checkout (a copied ``mlflow.db``).

    MLflow keeps an experiment's artifact location as an absolute path: after
    ``cp -a`` of a checkout, the copy's runs would write into the original's
    ``mlartifacts/``.
    """
    expected = _artifact_location(uri, experiment)
    if expected is None or not location.startswith("file://") or location == expected:
        return
    db_file = _store_file(uri)
    raise TrackingError(
        f"{db_file}: experiment {experiment!r} keeps its artifacts in {location.removeprefix('file://')}, not beside "
        "this "
        f"store ({expected.removeprefix('file://')}): the store was copied from another checkout. Move it away "
        f"(mv {db_file} {db_file}.copied) to start a fresh one here, or point MLFLOW_TRACKING_URI at the original's "
        "store."
    )


def _damaged(uri: str, error: Exception) -> TrackingError:
    db_file = _store_file(uri)
    where = str(db_file) if db_file else uri
    return TrackingError(
        f"{where}: the MLflow store cannot be read ({type(error).__name__}: {str(error).splitlines()[0][:200]}). "
        + (
            f"If the file is damaged, move it away (mv {db_file} {db_file}.damaged) to start a fresh store; the runs "
            "in it "
            "are lost, metrics/, plots/ and data/ are not."
            if db_file
            else "Is the tracking server up?"
        )
    )


@contextmanager
def _creation_lock(uri: str):
    """Hold an exclusive lock beside a local store while its tables (and the stage's experiment) are created.

    MLflow creates a new sqlite store's tables on first use, and two processes
    doing it at once (``dvc queue start -j 2`` on a fresh checkout) collide:
    one fails with "duplicate column name". The lock (``<db>-pglab.lock``,
    ignored like ``mlflow.db-*``) makes the second wait for the first; a
    server does its own creation.
    """
    db_file = _store_file(uri)
    if db_file is None:
        yield
        return
    import fcntl

    db_file.parent.mkdir(parents=True, exist_ok=True)
    with open(db_file.with_name(db_file.name + "-pglab.lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class Run:
    """One MLflow run with buffered metrics; end it with :meth:`end`."""

    def __init__(self, client, run_id: str, uri: str = ""):
        self.client = client
        self.run_id = run_id
        self.uri = uri  # where the run lives, named in the error if a tracking server stops answering
        self._metrics: list = []

    def log_params(self, params: Mapping[str, Any]) -> None:
        from mlflow.entities import Param

        items = [Param(str(key), str(value)[:6000]) for key, value in params.items()]
        for i in range(0, len(items), 100):
            _send(self.uri, partial(self.client.log_batch, self.run_id, params=items[i : i + 100]))

    def log_metrics(self, metrics: Mapping[str, float], step: int = 0) -> None:
        """Buffer metrics (NaN/None are skipped: MLflow's UI cannot compare them)."""
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        for key, value in metrics.items():
            if value is None or value != value:
                continue
            self._metrics.append(Metric(key, float(value), now, int(step)))
        if len(self._metrics) >= MAX_BATCH:
            self.flush()

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        from mlflow.entities import RunTag

        items = [RunTag(str(key), str(value)) for key, value in tags.items()]
        _send(self.uri, lambda: self.client.log_batch(self.run_id, tags=items))

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        _send(self.uri, lambda: self.client.log_artifact(self.run_id, str(path), artifact_path))

    def flush(self) -> None:
        while self._metrics:
            batch, self._metrics = self._metrics[:MAX_BATCH], self._metrics[MAX_BATCH:]
            _send(self.uri, partial(self.client.log_batch, self.run_id, metrics=batch))

    def end(self, status: str = "FINISHED") -> None:
        self.flush()
        _send(self.uri, lambda: self.client.set_terminated(self.run_id, status=status))


class StageTracker:
    """The parent run of one DVC stage execution, and a factory of its child runs.

    Use as a context manager: the parent run ends FINISHED on success, FAILED on
    an exception and KILLED on SIGTERM / Ctrl-C (children still open likewise).

    Args:
        root: repository root (for the default store and the git tags).
        experiment: MLflow experiment (one per stage family), e.g. "gradient_study".
        stage: DVC stage name.
        params: the stage's resolved params (logged flat on the parent run).
        params_hash: hash of those params.
        profile: params profile (default, tiny, paper).
    """

    def __init__(
        self, root: Path, experiment: str, stage: str, params: Mapping[str, Any], params_hash: str, profile: str
    ):
        self.root = Path(root)
        self.experiment = experiment
        self.stage = stage
        self.params = params
        self.tags = {
            "pglab.git_commit": git_commit(self.root),
            "pglab.git_dirty": str(git_dirty(self.root)).lower(),
            TAG_STAGE: stage,
            "pglab.params_hash": params_hash,
            "pglab.profile": profile,
            TAG_PID: str(os.getpid()),
            TAG_HOST: socket.gethostname(),
            "mlflow.source.git.commit": git_commit(self.root),
        }
        if os.environ.get("DVC_EXP_NAME"):  # set by `dvc exp run`: a row of `dvc exp show` leads here
            self.tags[TAG_DVC_EXP] = os.environ["DVC_EXP_NAME"]
        self.uri = tracking_uri(self.root)
        self._parent: Run | None = None
        self._open: list[Run] = []
        self._previous_sigterm: Callable[[int, FrameType | None], Any] | int | None = None

    @property
    def parent(self) -> Run:
        """The stage's parent run, open inside the ``with`` block."""
        if self._parent is None:
            raise RuntimeError(
                f"the tracker of stage {self.stage} has no parent run: use it as `with StageTracker(...)`"
            )
        return self._parent

    def __enter__(self) -> StageTracker:
        from mlflow.tracking import MlflowClient

        self._scope = ExitStack()
        if _is_server(self.uri):
            self._scope.enter_context(_environ(HTTP_DEFAULTS, override=False))
        try:
            self._open_parent(MlflowClient)
        except BaseException:
            self._scope.close()
            raise
        self._previous_sigterm = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
        return self

    def _open_parent(self, client_class) -> None:
        try:
            with _creation_lock(self.uri):  # the client opens the store, which creates a new one's tables
                if (db_file := _store_file(self.uri)) is not None:
                    seed_new_store(db_file)  # MLflow's empty schema, copied instead of migrated (seconds)
                self.client = client_class(tracking_uri=self.uri)
                self.experiment_id = self._experiment_id()
            self._sweep_stale_runs()
        except TrackingError:
            raise
        except Exception as e:  # sqlite "database disk image is malformed", "file is not a database", ...
            raise _damaged(self.uri, e) from e
        run = _send(
            self.uri,
            lambda: self.client.create_run(
                self.experiment_id, run_name=f"{self.stage}", tags={**self.tags, "pglab.role": "parent"}
            ),
        )
        self._parent = Run(self.client, run.info.run_id, self.uri)
        self._parent.log_params(_flatten(self.params))

    def __exit__(self, exc_type, exc, tb) -> None:
        signal.signal(signal.SIGTERM, self._previous_sigterm or signal.SIG_DFL)
        status = "FINISHED" if exc_type is None else ("KILLED" if exc_type is KeyboardInterrupt else "FAILED")
        try:
            with ExitStack() as scope:
                if isinstance(exc, TrackingError):  # the server is gone: one try each, not another ~10 s
                    scope.enter_context(_environ({"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "0"}, override=True))
                for run in reversed(self._open):
                    run.end(status)
                if self._parent is not None:
                    self._parent.end(status)
        except Exception:
            if exc_type is None:
                raise
            # The stage's own error is the one to report. Runs left RUNNING are
            # marked KILLED by the stage's next execution (_sweep_stale_runs).
        finally:
            self._open.clear()
            self._scope.close()

    def _experiment_id(self) -> str:
        exp = _send(self.uri, lambda: self.client.get_experiment_by_name(self.experiment))
        if exp is None:
            location = _artifact_location(self.uri, self.experiment)
            try:
                experiment_id = _send(
                    self.uri,
                    lambda: self.client.create_experiment(
                        self.experiment, artifact_location=location, tags=self._experiment_tags()
                    ),
                )
                return experiment_id
            except TrackingError:
                raise
            except Exception:
                # Another process created it first.
                exp = _send(self.uri, lambda: self.client.get_experiment_by_name(self.experiment))
        _check_artifact_location(self.uri, self.experiment, exp.artifact_location)
        for key, value in self._experiment_tags().items():  # a store made before the tag existed, or an old note
            if exp.tags.get(key) != value:
                _send(self.uri, partial(self.client.set_experiment_tag, exp.experiment_id, key, value))
        return exp.experiment_id

    def _experiment_tags(self) -> dict[str, str]:
        """The model-training kind and, for a known experiment, its description (``mlflow.note.content``)."""
        tags = dict([EXPERIMENT_KIND])
        if self.experiment in NOTES:
            tags[NOTE_TAG] = NOTES[self.experiment]
        return tags

    def _sweep_stale_runs(self) -> None:
        """Mark KILLED the RUNNING runs of this stage whose process is gone (kill -9, power loss)."""
        host = socket.gethostname()
        runs = _send(
            self.uri,
            lambda: self.client.search_runs(
                [self.experiment_id], filter_string="attributes.status = 'RUNNING'", max_results=5000
            ),
        )
        for run in runs:
            tags = run.data.tags
            if tags.get(TAG_STAGE) != self.stage or tags.get(TAG_HOST) != host:
                continue
            pid = int(tags.get(TAG_PID, "0") or 0)
            if pid and pid != os.getpid() and not _pid_alive(pid):
                _send(self.uri, partial(self.client.set_terminated, run.info.run_id, status="KILLED"))

    def child(self, name: str, tags: Mapping[str, Any], params: Mapping[str, Any] | None = None) -> Run:
        """Open a child run of the parent (end it with ``run.end()``)."""
        all_tags = {**self.tags, **{key: str(value) for key, value in tags.items()}}
        all_tags["mlflow.parentRunId"] = self.parent.run_id
        all_tags["pglab.role"] = "child"
        info = _send(self.uri, lambda: self.client.create_run(self.experiment_id, run_name=name, tags=all_tags))
        run = Run(self.client, info.info.run_id, self.uri)
        if params:
            run.log_params(params)
        self._open.append(run)
        return run

    def end_child(self, run: Run) -> None:
        run.end("FINISHED")
        self._open.remove(run)

    def log_child(
        self,
        name: str,
        tags: Mapping[str, Any],
        params: Mapping[str, Any] | None = None,
        metrics: Mapping[str, float] | None = None,
        steps: Iterable[tuple[int, Mapping[str, float]]] = (),
    ) -> None:
        """One whole child run: ``metrics`` at step 0, then each ``(step, metrics)`` of ``steps``, then ended."""
        run = self.child(name, tags=tags, params=params)
        if metrics is not None:
            run.log_metrics(metrics)
        for step, values in steps:
            run.log_metrics(values, step=step)
        self.end_child(run)

    def register_network(
        self,
        run: Run,
        network: Any,
        input_example: Any,
        name: str,
        checkpoint: str | Path | None = None,
    ) -> str:
        """Log ``network`` (a torch module) as an MLflow model on ``run`` and register it as ``name``.

        ``input_example``: >= 2 rows of real inputs, one array or ``{argument name: array}`` in the order of
        ``forward``'s arguments. ``checkpoint``: the file the stage wrote for it (the DVC output), carried in
        the model. The version is tagged with this stage's provenance; returns its number
        (:func:`pglab.tracking.model_registry.log_network`).
        """
        from pglab.tracking.model_registry import log_network

        try:  # not retried on a sqlite lock like _send's calls: a second try could register a second version
            return log_network(
                self.client,
                self.uri,
                self.experiment_id,
                run.run_id,
                network,
                input_example,
                name,
                self.tags,
                checkpoint,
                self.root,
            )
        except Exception as e:
            if _is_server(self.uri) and _unreachable(e):
                raise _server_gone(self.uri, e) from None
            raise


def _raise_keyboard_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, value in d.items():
        key = f"{prefix}{k}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, f"{key}."))
        else:
            out[key] = value
    return out
