"""A new local MLflow store starts as a copy of an empty one: MLflow's schema is built once per MLflow version.

MLflow builds a new sqlite store by running its whole migration history (≈ 70 alembic revisions): 4–10 s
on this machine for an empty database, paid by the first stage of every fresh checkout, every copy of
one and every test that starts its own store. The result depends only on the MLflow version, so
:func:`seed_new_store` builds it once per version, by MLflow's own code, into a template in pglab's cache
folder, and copies that to each new store's path. In the copy, the one row MLflow writes beside the
schema, its ``Default`` experiment, gets what MLflow would have written there and then: its creation
time and its artifact location ``<cwd>/mlruns/0`` (pglab's own experiments keep their artifacts beside
the database, :func:`pglab.tracking.mlflow_tracker._artifact_location`).

The caller holds the store's creation lock (``mlflow_tracker._creation_lock``); the template itself is
written to a temporary file and renamed, so two processes building it at once both leave a whole one.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import tempfile
import time
from pathlib import Path

CACHE_ENV = "PGLAB_CACHE_DIR"
"""The cache folder (default ``$XDG_CACHE_HOME/pglab``, else ``~/.cache/pglab``)."""


def cache_dir() -> Path:
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pglab"


def template_path() -> Path:
    """The empty store of the installed MLflow version (built on first use)."""
    from mlflow.version import VERSION

    return cache_dir() / f"mlflow-{VERSION}-empty.db"


def _build_template(path: Path) -> None:
    """An empty store built by MLflow itself (its migrations), written whole or not at all."""
    from mlflow.tracking import MlflowClient

    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent, prefix=".build-") as folder:
        built = Path(folder) / "empty.db"
        MlflowClient(tracking_uri=f"sqlite:///{built}").search_experiments()  # opening creates the schema
        os.replace(built, path)


def seed_new_store(db_file: Path) -> bool:
    """Give a store that does not exist yet MLflow's empty schema from the template; whether it did.

    An existing file is never touched (a damaged one is reported by the caller's open, as before).
    """
    if db_file.exists():
        return False
    template = template_path()
    if not template.is_file():
        _build_template(template)
    db_file.parent.mkdir(parents=True, exist_ok=True)
    partial = db_file.with_name(f".{db_file.name}.seed.tmp")
    shutil.copyfile(template, partial)
    now_ms = int(time.time() * 1000)
    default_location = str(Path.cwd().resolve() / "mlruns" / "0")  # MLflow's own default for a sqlite store
    with sqlite3.connect(partial) as database:
        database.execute(
            "UPDATE experiments SET artifact_location = ?, creation_time = ?, last_update_time = ? "
            "WHERE experiment_id = 0",
            (default_location, now_ms, now_ms),
        )
    database.close()
    os.replace(partial, db_file)
    return True
