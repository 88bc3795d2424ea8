"""The one way to run many independent trials in parallel: ``run_trials`` over ``worker_pool``.

A *trial* is a picklable value and a picklable function runs it: ``run_trials(fn, trials, jobs)``
calls ``fn(trial)`` for every trial in ``jobs`` worker processes (``jobs=1``: here, in order) and
returns the results in the trials' order, with a progress bar (ETA over trials) on stderr. The
papers' reproductions run their grids on it (the SCARA gain maps and iso-ICE line, the RRPR
transpose-Jacobian map, the inertial axis's maps, the 2R frequency responses), and so do
``fo-envs sweep``'s local backend (``baselines.sweep``, which adds the resuming: it hands over only
the trials not yet recorded in its DIR) and ``python -m baselines`` (``baselines.runner.run_plan``).
It lives here, in the bottom layer, so that ``fo_envs`` never imports ``baselines``.

Each trial builds its own env, so a result depends on its trial alone, never on ``jobs`` or on
the order the workers finish in. MuJoCo's warnings (an unstable gain point) raised in a worker
are sent back with the result and given to this process's MuJoCo warning handler
(``mujoco.set_mju_user_warning``, as ``fo-envs reproduce`` sets one to report them in words), so
they count as if the trial had run here; with no handler they go to stderr, never to stdout.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from collections.abc import Callable, Iterable
from typing import Any


def _one_thread() -> None:
    """Worker start: one thread for torch and BLAS, since the pool already uses every core."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"


def check_jobs(jobs) -> int:
    """``jobs`` if it is an integer >= 1; else ``ValueError`` naming it."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    return jobs


def default_jobs() -> int:
    """The machine's cores; 1 inside a worker process (a reproduction run by ``fo-envs reproduce
    --all``'s pool, a sweep trial), so that pools never nest."""
    if multiprocessing.parent_process() is not None:
        return 1
    return os.cpu_count() or 1


def worker_pool(jobs: int, items: int | None = None):
    """The process pool every multi-process run uses: ``jobs`` workers (at most ``items``), started
    by forkserver or spawn, each with one thread for torch and BLAS. Raises ``ValueError`` for a
    bad ``jobs``."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_all_start_methods, get_context

    check_jobs(jobs)
    # forkserver/spawn, never fork: a forked torch or MuJoCo state is not safe
    ctx = get_context("forkserver" if "forkserver" in get_all_start_methods() else "spawn")
    workers = jobs if items is None else min(jobs, max(int(items), 1))
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_one_thread)


def _call(fn: Callable[[Any], Any], trial: Any) -> tuple[Any, list[str]]:
    """In a worker: ``fn(trial)`` and the MuJoCo warnings it raised (caught, not printed)."""
    import mujoco

    caught: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)
    try:
        return fn(trial), caught
    finally:
        mujoco.set_mju_user_warning(previous)


def _forward(warnings: list[str]) -> None:
    """A worker's MuJoCo warnings, to this process's handler (else to stderr)."""
    if not warnings:
        return
    import mujoco

    handler = mujoco.get_mju_user_warning()
    for message in warnings:
        if handler is not None:
            handler(message)
        else:
            print(f"MuJoCo warning (in a worker process): {message.strip()}", file=sys.stderr, flush=True)


def run_trials(fn: Callable[[Any], Any], trials: Iterable[Any], jobs: int | None = None,
               desc: str | None = None, progress: bool = True,
               on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``[fn(t) for t in trials]``, computed in ``jobs`` worker processes (default:
    ``default_jobs()``; ``jobs=1`` or a single trial: in this process). ``on_result(i, result)`` is
    called here as each trial ends (in the order they end), e.g. to write it down at once so a
    killed run keeps it. An exception of ``fn`` cancels the trials not started and is raised here.
    ``fn`` must be a module-level function (or a ``functools.partial`` of one), and the trials and
    results picklable."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    from tqdm import tqdm

    trials = list(trials)
    jobs = default_jobs() if jobs is None else check_jobs(jobs)
    results: list[Any] = [None] * len(trials)
    with tqdm(total=len(trials), desc=desc, unit="trial", disable=not progress) as bar:

        def done(i: int, result: Any) -> None:
            results[i] = result
            if on_result is not None:
                on_result(i, result)
            bar.update(1)

        if jobs == 1 or len(trials) <= 1:
            for i, trial in enumerate(trials):
                done(i, fn(trial))
            return results
        with worker_pool(jobs, len(trials)) as pool:
            futures = {pool.submit(_call, fn, trial): i for i, trial in enumerate(trials)}
            try:
                for future in as_completed(futures):
                    result, warned = future.result()
                    _forward(warned)
                    done(futures[future], result)
            except BrokenProcessPool as exc:
                raise RuntimeError(
                    "a worker process died (its error is above on stderr). Workers start by forkserver "
                    "or spawn and import the main module again: a script that runs trials must do so "
                    "under `if __name__ == '__main__':`; or pass jobs=1 to run them in this process"
                ) from exc
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
    return results
