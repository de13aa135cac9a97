"""The in-process backend: no pickling, easy to debug, the reference every other backend must match."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

from pglab.executor.base import Call, Executor, clear_cache, invoke, unwrap


class SerialExecutor(Executor):
    name = "serial"

    def __init__(self, workers: int = 1):
        super().__init__(1)

    def run(self, calls: Sequence[Call]) -> Iterator[tuple[str, Any, float]]:
        for call in calls:
            key, succeeded, value, seconds = invoke(call)
            yield key, unwrap(key, succeeded, value), seconds

    def close(self) -> None:
        clear_cache()
