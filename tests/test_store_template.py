"""A new local store is a copy of MLflow's empty schema (pglab.tracking.store_template), equal to what MLflow builds."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from pglab.tracking import StageTracker, store_template
from pglab.tracking.store_template import seed_new_store, template_path


def clauses(sql: str | None) -> list[str]:
    """A CREATE statement's lines as a sorted list: MLflow's own builds list a table's CHECK constraints in an
    order that varies from process to process (alembic recreates the table from a set), the clauses do not."""
    return sorted(line.strip().rstrip(",").strip() for line in (sql or "").splitlines())


def schema(db_file: Path) -> dict:
    """Every table's and index's SQL clauses, the migration head, and the Default experiment's row but its times."""
    with sqlite3.connect(db_file) as db:
        rows = db.execute("SELECT type, name, sql FROM sqlite_master WHERE name NOT LIKE 'sqlite_%'")
        objects = sorted((kind, name, clauses(sql)) for kind, name, sql in rows)
        head = db.execute("SELECT version_num FROM alembic_version").fetchall()
        default = db.execute(
            "SELECT experiment_id, name, artifact_location, lifecycle_stage FROM experiments"
        ).fetchall()
    return {"objects": objects, "head": head, "experiments": default}


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv(store_template.CACHE_ENV, str(tmp_path / "cache"))
    return tmp_path / "cache"


def test_a_seeded_store_is_what_mlflow_builds(cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    built = tmp_path / "built" / "mlflow.db"
    built.parent.mkdir()
    MlflowClient(tracking_uri=f"sqlite:///{built}").search_experiments()
    seeded = tmp_path / "seeded" / "mlflow.db"
    assert seed_new_store(seeded)
    assert template_path().parent == cache and template_path().is_file()
    assert schema(seeded) == schema(built)
    assert schema(seeded)["head"] and len(schema(seeded)["objects"]) > 20  # a real schema, not an empty file
    # MLflow opens it without migrating: its store sees the head revision and the Default experiment
    names = [e.name for e in MlflowClient(tracking_uri=f"sqlite:///{seeded}").search_experiments()]
    assert names == ["Default"]


def test_an_existing_store_is_never_touched(cache, tmp_path):
    db_file = tmp_path / "mlflow.db"
    db_file.write_bytes(b"not a database")  # a damaged store must reach the open that reports it
    assert not seed_new_store(db_file)
    assert db_file.read_bytes() == b"not a database"
    assert not template_path().exists()  # nothing was built for it


def test_the_template_is_built_once(cache, tmp_path):
    assert seed_new_store(tmp_path / "a" / "mlflow.db")
    built = template_path().stat().st_mtime_ns
    assert seed_new_store(tmp_path / "b" / "mlflow.db")
    assert template_path().stat().st_mtime_ns == built
    assert not list(cache.glob(".build-*")) and not list((tmp_path / "b").glob(".*.tmp"))


def test_a_stage_on_a_new_store_runs_on_the_seeded_schema(cache, tmp_path, monkeypatch):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    monkeypatch.setenv("MLFLOW_TRACKING_URI", uri)
    with StageTracker(tmp_path, "study", "study", {"a": 1}, "h1", "tiny") as tracker:
        tracker.end_child(tracker.child("cell", tags={}))
    assert template_path().is_file()  # the store came from the template
    client = MlflowClient(tracking_uri=uri)
    runs = client.search_runs([client.get_experiment_by_name("study").experiment_id])
    assert sorted(r.data.tags["pglab.role"] for r in runs) == ["child", "parent"]
