"""Where units of work run: in-process, a local process pool or a Ray cluster (docs/DESIGN.md, "Units of work").

A stage cuts its work into units (:mod:`pglab.units`): pure functions of
their key, params and seed.  An executor only runs them and hands each result
back as it arrives; it never decides a result.  The backend comes from the
environment, never from params.yaml, so switching it reruns no DVC stage:

* ``PGLAB_EXECUTOR=serial`` (in-process; the default with one worker),
  ``processes`` (a local process pool; the default with more) or ``ray``;
* ``PGLAB_WORKERS=N`` (default: the cores this process may use);
* ``RAY_ADDRESS=HOST:PORT`` joins a running Ray cluster (else a local
  instance on 127.0.0.1 sized to ``PGLAB_WORKERS``).
"""

from pglab.executor.base import Call, Executor, ExecutorError, Shared, UnitFailed, cached
from pglab.executor.select import BACKENDS, from_env, workers_from_env

__all__ = [
    "BACKENDS",
    "Call",
    "Executor",
    "ExecutorError",
    "Shared",
    "UnitFailed",
    "cached",
    "from_env",
    "workers_from_env",
]
