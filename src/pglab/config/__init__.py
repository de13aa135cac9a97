"""params.yaml: loading, profiles and validation (the library itself never reads params files).

The models of every section live in :mod:`pglab.config.params` (library configs such as
``MCTSConfig`` are models themselves, built from :mod:`pglab.config.fields`).  ``load_params`` is
imported on first use: the library's config modules import ``pglab.config.fields``, and loading
the params models imports those modules in turn.
"""

from typing import Any

from pglab.config.fields import ParamsError

__all__ = ["ParamsError", "load_params", "params_hash"]


def __getattr__(name: str) -> Any:
    if name in ("load_params", "params_hash"):
        from pglab.config import load

        return getattr(load, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
