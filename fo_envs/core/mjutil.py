"""Small MuJoCo accessors shared by the scenario models."""

from __future__ import annotations

import os
import queue
import threading

import mujoco
import numpy as np


def site_xyz_yaw(data: mujoco.MjData, site: int) -> np.ndarray:
    """[x, y, z, yaw] of a site: Schoenflies-motion external coordinates (m, rad)."""
    pos = data.site_xpos[site]
    xmat = data.site_xmat[site]
    return np.array([pos[0], pos[1], pos[2], np.arctan2(xmat[3], xmat[0])])


def site_jacobian_xyz_yaw(model: mujoco.MjModel, data: mujoco.MjData, site: int) -> np.ndarray:
    """d[x, y, z, yaw]/dq over all dofs (4 x nv), from ``mj_jacSite``."""
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, site)
    return np.vstack([jp, jr[2:3]])


def physics_clock(n: int, dt: float) -> np.ndarray:
    """MuJoCo's ``data.time`` after 0, 1, ..., n steps of ``dt`` from 0: it adds ``dt`` at each step,
    so entry j is the sequential sum of j steps (``np.add.accumulate``), not ``j * dt``. A batched env
    whose envs share one model sets each env's own clock from it."""
    return np.concatenate([[0.0], np.add.accumulate(np.full(int(n), float(dt)))])


class PhysicsThreads:
    """``mujoco.mj_step`` of many (model, data) pairs on ``threads`` threads, this one included.

    MuJoCo releases Python's GIL inside ``mj_step``, so the envs of a vector-env batch can step their
    own models at once: each pair is stepped by exactly the call a single env makes, on its own data,
    so every env keeps its bits (only which core computes it changes). Measured on this project's
    2-core machine (docs/benchmark.md, "Vector envs"): the control period of 16 SCARA models took
    727-799 us on 2 threads against 1,409-1,454 us on one (the 16 3-PUU models of a vector env:
    2,793-3,552 us against 5,016 us); MuJoCo's own ``mujoco.batch.Batch`` took 700 us for the SCARA's
    but steps copies of the data, which an env would then copy back (9 us an env). A
    ``ThreadPoolExecutor`` cost ~30 us more a call than the plain queues used here.

    ``map(fn, items)`` runs any ``fn`` that releases the GIL the same way (a ``core.jit`` kernel: the
    cable robot's law and physics steps). This thread and the helpers take the pairs (items) from one
    shared iterator, each the next when it is free.
    ``threads=1`` is the plain loop. An error (MuJoCo's ``FatalError``) stops the thread it is raised
    in, the others step the rest, and it is raised here once they are done. One call at a time (a
    lock). Safe across ``fork``: a child process gets fresh helpers when it first steps."""

    def __init__(self, threads: int = 1):
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise ValueError(f"threads must be an integer >= 1, got {threads!r}")
        self.threads = threads
        self._lock = threading.Lock()
        self._helpers: list | None = None  # (thread, its inbox) each, started at the first step
        self._pid = None
        self._done: queue.SimpleQueue = queue.SimpleQueue()
        self._pending = 0  # the helpers' answers not yet taken (> 0 only after an interrupted call)

    def _start(self) -> None:
        self._helpers, self._pid = [], os.getpid()
        self._done, self._pending = queue.SimpleQueue(), 0
        for k in range(1, self.threads):
            inbox: queue.SimpleQueue = queue.SimpleQueue()
            t = threading.Thread(target=self._serve, args=(inbox, self._done), daemon=True,
                                 name=f"fo_envs-physics-{k}")
            t.start()
            self._helpers.append((t, inbox))

    @staticmethod
    def _serve(inbox: queue.SimpleQueue, done: queue.SimpleQueue) -> None:
        while True:
            work = inbox.get()
            if work is None:
                return
            try:
                _each(*work)
                done.put(None)
            except BaseException as exc:  # raised by the caller
                done.put(exc)

    def step(self, work: list[tuple[mujoco.MjModel, mujoco.MjData, int]]) -> None:
        """``mujoco.mj_step(model, data, nstep)`` for each (model, data, nstep) of ``work``."""
        self.map(_step_one, work)

    def map(self, fn, items: list) -> None:
        """``fn(item)`` for each of ``items`` (a list), on the threads: ``fn`` pays only where it
        releases the GIL (``mj_step``, a ``jit`` kernel). Its return values are dropped."""
        if self.threads == 1 or len(items) < 2:
            _each(fn, items)
            return
        with self._lock:
            if self._helpers is None or self._pid != os.getpid():
                self._start()
            # one iterator for all threads: each takes the next item when it is free (next() of a
            # list iterator is atomic under the GIL), so a thread that starts late or runs slower
            # takes fewer (a helper whose core was idle ran 20-60% slower for a while, measured)
            while self._pending:  # a call interrupted (Ctrl-C) while its helpers worked: they finish first
                self._done.get()
                self._pending -= 1
            shared = iter(items)
            for _, inbox in self._helpers[:min(self.threads, len(items)) - 1]:
                inbox.put((fn, shared))
                self._pending += 1
            error = None
            try:
                _each(fn, shared)
            except BaseException as exc:
                error = exc
            while self._pending:  # every helper's answer, before raising
                answer = self._done.get()
                self._pending -= 1
                error = error or answer
            if error is not None:
                raise error

    def close(self) -> None:
        """Stop the helper threads (a later ``step`` starts new ones)."""
        with self._lock:
            if self._helpers is not None and self._pid == os.getpid():
                for _, inbox in self._helpers:
                    inbox.put(None)
                for t, _ in self._helpers:
                    t.join()
            self._helpers = None


def _each(fn, items) -> None:
    for item in items:
        fn(item)


def _step_one(work, step=mujoco.mj_step) -> None:
    step(work[0], work[1], work[2])  # (nstep positional: pybind11's cheaper call)
