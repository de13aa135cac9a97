"""Tracking: MLflow runs and DVC metrics/plots. The only package that logs."""

from pglab.tracking.dvc_outputs import metrics_path, series_path, write_series, write_stage_metrics
from pglab.tracking.mlflow_tracker import Run, StageTracker, TrackingError, tracking_uri
from pglab.tracking.provenance import git_commit, git_dirty, repo_root

__all__ = [
    "Run", "StageTracker", "TrackingError", "git_commit", "git_dirty", "metrics_path", "repo_root", "series_path",
    "tracking_uri", "write_series", "write_stage_metrics",
]
