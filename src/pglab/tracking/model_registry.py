"""Trained networks in MLflow's model registry, and ``models:/`` URIs back to pglab checkpoint files.

A stage that trains a network registers it with :func:`log_network` (through
``StageTracker.register_network``): an MLflow model of the ``pytorch`` flavour in the ``pt2`` format
(``torch.export``: a traced graph, loaded by ``mlflow.pytorch.load_model`` without pglab's code and
without unpickling anything), logged on the run that trained it, with a signature (one tensor spec per
input of ``forward`` and one for its output, the batch dimension -1) and an input example, and
registered under a name (``go_sl_policy``, ...). The version is tagged with the run's provenance (git
commit, dirty flag, DVC stage, params hash, profile) and, when given, the checkpoint file the stage wrote
(its path and SHA-256), which travels inside the model as an extra file. A registered model named in
:data:`pglab.tracking.experiment_notes.MODEL_NOTES` gets that paragraph as its description.

The checkpoint files stay the DVC outputs later stages read; the registry is where a person (the UI's
*Models* page) or a program outside the pipeline finds a network. :func:`checkpoint_file` turns
``models:/<name>/<version or latest>`` back into that checkpoint file, so pglab's own loaders (with their
SHA-256 check) read a registered network exactly as they read the file.
"""

from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pglab.tracking.experiment_notes import MODEL_NOTES

if TYPE_CHECKING:
    from torch import nn

MODELS_SCHEME = "models:/"
TAG_CHECKPOINT = "pglab.checkpoint"
TAG_CHECKPOINT_SHA256 = "pglab.checkpoint_sha256"
PROVENANCE_TAGS = ("pglab.git_commit", "pglab.git_dirty", "pglab.dvc_stage", "pglab.params_hash", "pglab.profile")
"""The run's tags each registered version carries: the code, the DVC stage and the params that made it."""
EXTRA_FILES = "extra_files"
"""Where ``mlflow.pytorch.log_model`` puts ``extra_files`` inside the model's artifacts."""

InputExample = np.ndarray | Mapping[str, np.ndarray]
"""One array (a network of one input) or the inputs of ``forward`` by name, in its argument order."""


def _inputs(input_example: InputExample) -> tuple[list[str | None], list[np.ndarray]]:
    if isinstance(input_example, np.ndarray):
        return [None], [input_example]
    return list(input_example), [np.asarray(value) for value in input_example.values()]


def _check_example(name: str, arrays: list[np.ndarray]) -> None:
    """pt2 traces a dynamic batch dimension only from an example of >= 2 rows (torch.export fixes size 1)."""
    for array in arrays:
        if array.ndim == 0 or array.shape[0] < 2:
            raise ValueError(
                f"model {name}: the input example needs a batch of >= 2 rows (one would fix the batch size), "
                f"got shape {array.shape}"
            )


def signature_of(network: nn.Module, input_example: InputExample):
    """The MLflow signature of ``network`` on ``input_example``: tensor specs with the batch dimension -1."""
    import torch
    from mlflow.models import ModelSignature
    from mlflow.types.schema import Schema, TensorSpec

    names, arrays = _inputs(input_example)
    with torch.no_grad():
        output = network(*(torch.from_numpy(array) for array in arrays)).numpy()
    inputs = Schema([TensorSpec(array.dtype, (-1, *array.shape[1:]), name) for name, array in zip(names, arrays)])
    return ModelSignature(inputs=inputs, outputs=Schema([TensorSpec(output.dtype, (-1, *output.shape[1:]))]))


@contextmanager
def _fluent(uri: str, experiment_id: str) -> Iterator[None]:
    """MLflow's fluent API (which ``log_model`` uses) pointed at this store and experiment for the block.

    The variables are read on each call; without the experiment MLflow would put the model's artifacts
    under the default experiment's ``./mlruns``.
    """
    names = ("MLFLOW_TRACKING_URI", "MLFLOW_EXPERIMENT_ID")
    saved = {key: os.environ.get(key) for key in names}
    os.environ.update({"MLFLOW_TRACKING_URI": uri, "MLFLOW_EXPERIMENT_ID": experiment_id})
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def _skip_package_scan() -> None:
    """Spare ``log_model`` its scan of every installed distribution (≈ 2 s per process).

    MLflow checks the logged requirements (``torch==...`` and its own pin) against the environment, and to
    name packages it first maps every importable module to its distribution by reading each installed
    package's file list (``importlib_metadata.packages_distributions``), once per process. The two packages
    checked are importable under their own names, so the map they need is theirs alone; the check itself
    still runs on the installed versions. (A private name of the pinned MLflow: if it goes, MLflow scans.)
    """
    from mlflow.utils import requirements_utils

    if getattr(requirements_utils, "_MODULES_TO_PACKAGES", ...) is None:
        setattr(requirements_utils, "_MODULES_TO_PACKAGES", {"torch": ["torch"], "mlflow": ["mlflow"]})  # noqa: B010


def sha256_of(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def log_network(
    client,
    uri: str,
    experiment_id: str,
    run_id: str,
    network: nn.Module,
    input_example: InputExample,
    name: str,
    tags: Mapping[str, Any],
    checkpoint: str | os.PathLike | None = None,
    root: Path | None = None,
) -> str:
    """Log ``network`` as an MLflow model on run ``run_id``, register it as ``name``; the new version number.

    Args:
        client: the ``MlflowClient`` of the store ``uri``.
        network: a torch module whose ``forward`` takes the example's arrays as tensors, in order.
        input_example: >= 2 rows of real inputs (``InputExample``); its dtypes are the signature's.
        name: the registered model's name (also the logged model's name).
        tags: the run's tags; :data:`PROVENANCE_TAGS` among them go on the version.
        checkpoint: the checkpoint file the stage wrote for ``network`` (the DVC output), carried inside the
            model and named (path relative to ``root``, SHA-256) in the version's tags.
    """
    import mlflow
    import torch

    names, arrays = _inputs(input_example)
    _check_example(name, arrays)
    version_tags = {key: str(tags[key]) for key in PROVENANCE_TAGS if key in tags}
    extra_files = None
    if checkpoint is not None:
        path = Path(checkpoint)
        shown = os.path.relpath(path, root) if root is not None else str(path)
        version_tags.update({TAG_CHECKPOINT: shown, TAG_CHECKPOINT_SHA256: sha256_of(path)})
        extra_files = [str(path)]
    _skip_package_scan()
    was_training = network.training
    network.eval()
    try:
        with _fluent(uri, experiment_id):
            info = mlflow.pytorch.log_model(
                network,
                name=name,
                signature=signature_of(network, input_example),
                input_example=arrays[0] if names == [None] else tuple(arrays),
                registered_model_name=name,
                run_id=run_id,
                serialization_format="pt2",
                # the graph needs torch only; naming it skips MLflow's inference of requirements (a subprocess)
                pip_requirements=[f"torch=={torch.__version__.split('+')[0]}"],
                extra_files=extra_files,
                tags=version_tags,
            )
    finally:
        network.train(was_training)
    version = str(info.registered_model_version)
    for key, value in version_tags.items():
        client.set_model_version_tag(name, version, key, value)
    if name in MODEL_NOTES and client.get_registered_model(name).description != MODEL_NOTES[name]:
        client.update_registered_model(name, description=MODEL_NOTES[name])
    return version


def checkpoint_file(reference: str | None, uri: str | None = None) -> str | None:
    """``reference`` itself, or for ``models:/<name>/<version|latest>`` the checkpoint file inside that model.

    The registry is the store ``uri`` (default: ``MLFLOW_TRACKING_URI``, else the enclosing checkout's
    ``mlflow.db``). The model's artifacts are downloaded to a temporary folder removed when the process
    exits. A name or version the registry does not hold, or a model that carries no checkpoint, is a
    ValueError naming the URI and the store.
    """
    if reference is None or not reference.startswith(MODELS_SCHEME):
        return reference
    import mlflow.artifacts

    from pglab.tracking.mlflow_tracker import tracking_uri
    from pglab.tracking.provenance import repo_root

    uri = uri or tracking_uri(repo_root())

    folder = tempfile.mkdtemp(prefix="pglab-model-")
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    try:
        local = Path(
            mlflow.artifacts.download_artifacts(
                artifact_uri=reference, dst_path=folder, tracking_uri=uri, registry_uri=uri
            )
        )
    except Exception as error:  # MlflowException for an unknown name or version, OSError for a damaged store
        first_line = (str(error).splitlines() or [type(error).__name__])[0][:200]
        raise ValueError(
            f"{reference}: not in the model registry of {uri} ({first_line}); the stage that trains the network "
            "registers it (dvc repro), or set MLFLOW_TRACKING_URI to the store that holds it"
        ) from None
    files = sorted((local / EXTRA_FILES).glob("*.pt"))
    if len(files) != 1:
        raise ValueError(f"{reference}: the registered model carries {len(files)} checkpoint files, expected one")
    return str(files[0])
