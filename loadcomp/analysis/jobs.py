"""The analyses' parallel jobs: a pool of ``jobs`` processes, or every job here for ``jobs`` ≤ 1.

Both run the same jobs in the same order of results, so an analysis gives the same rows either
way. The pool forks (the jobs' functions and their imports come with the parent)."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any


class Here(Executor):
    """Each job run at once, in this process."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        f: Future[Any] = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except Exception as e:  # noqa: BLE001 - raised at result(), as a pool's job would
            f.set_exception(e)
        return f


def executor(jobs: int) -> Executor:
    """A pool of ``jobs`` forked processes, or :class:`Here` for ``jobs`` ≤ 1."""
    return (ProcessPoolExecutor(max_workers=jobs, mp_context=get_context("fork")) if jobs > 1
            else Here())


__all__ = ["Here", "executor"]
