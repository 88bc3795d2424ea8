"""The native vector env: N copies of one scenario, in batches, one batch per worker process or all
in this one with its physics on threads (issue 16, item 3).

``gym.make_vec(id, num_envs=N)`` builds a :class:`ControlledVectorEnv` for every fo_envs id (its
``vector_entry_point``; ``vectorization_mode="sync"`` or ``"async"`` still give Gymnasium's own).

Why batches. Each env spends much of a step in Python (its controller, reward and observation): the
scenario's batched class (``core.batched``) computes a batch's step for its N envs at once on numpy
arrays, and the cost of a process hop, where there is one, is paid once per batch, not once per env.

Two layouts, chosen per scenario (``BatchedScenario.in_one_process``; ``workers`` overrides it):

* **One process, physics on threads.** MuJoCo releases the GIL inside ``mj_step``, so the envs' own
  models step a control period on every core at once (``core.mjutil.PhysicsThreads``, one call a
  batch step) while the batch's Python runs once. Where the physics is most of a step (the SCARA,
  the 3-PUU, the 2R arm) or one model holds the batch (the inertial axis, the RRPR), this measured
  faster than worker processes, which pay ~300 us a step to pickle and pipe the answers
  (docs/benchmark.md, "Vector envs"). Threads around whole env steps did not pay (measured in session
  6: 0.55x on the cable robot, whose Python runs at every physics step between short ``mj_step``
  calls, and the GIL changes hands at each).
* **A worker process per core**, for the scenarios whose Python runs at the physics rate (the vacuum
  gripper's and the cable robot's force laws) or is most of a step (the ankle): the N envs are
  split into ``workers`` contiguous batches; batch 0 steps in this process and each other batch in
  a worker process, while the others work. The parent sends one message per worker per step, and a
  waiting process polls its pipe for ``SPIN_S`` before it sleeps.

Each batch is Gymnasium's ``SyncVectorEnv`` of the env class itself (no ``gym.make`` checker wrappers:
each env refuses ``step`` before ``reset`` itself), with its infos built once per batch.

Env i is the env ``gym.make`` builds, unwrapped, and gives exactly the single env's trajectory for its
seed (tests/core/test_vector.py, tests/envs/test_<name>_batched.py). Seeds, ``reset_mask`` and
autoreset follow Gymnasium's rules as ``SyncVectorEnv`` does: ``reset(seed=s)`` seeds env i with
``s + i``; ``autoreset_mode`` is ``"NextStep"`` (the default), ``"SameStep"`` or ``"Disabled"``
(``gymnasium.vector.AutoresetMode``); infos are
Gymnasium's dict of arrays with ``_key`` masks, merged across batches.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import sys
import time
import traceback
from functools import partial
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from gymnasium.vector.utils import batch_space

from fo_envs.core.batched import ColumnInfos, batched_class
from fo_envs.core.contract import check_keywords
from fo_envs.core.controlled_env import ControlledEnv
from fo_envs.core.mjutil import PhysicsThreads
from fo_envs.core.parallel import default_jobs


def _check_count(name: str, value, *, allow_none: bool = False) -> int | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        extra = " (or None)" if allow_none else ""
        raise ValueError(f"{name} must be an integer >= 1{extra}, got {value!r}")
    return int(value)


def batch_sizes(num_envs: int, workers: int) -> list[int]:
    """The sizes of ``workers`` contiguous batches of ``num_envs`` envs, as equal as they can be
    (the first ``num_envs % workers`` one larger)."""
    q, r = divmod(num_envs, workers)
    return [q + (w < r) for w in range(workers)]


class _Batch(SyncVectorEnv):
    """One batch: Gymnasium's ``SyncVectorEnv`` of the env class itself, whose ``step`` builds the
    infos once per batch (``stack_infos``) instead of once per env and key (``_add_info``), which cost
    about 60 us per env step (a quarter of the 2R arm's step); the result is the same dict of arrays."""

    def __init__(self, env_class: type, n: int, env_kwargs: dict, autoreset_mode, threads: int = 1):
        super().__init__([partial(env_class, **env_kwargs)] * n, copy=False, autoreset_mode=autoreset_mode)
        #: the scenario's batched class for these keywords (None: env by env); ``stepper`` is built from
        #: the envs whenever they may have changed outside a step (``_fresh``)
        self.batched = batched_class(env_class, self.envs[0].keywords)
        self._stepper = None
        #: the threads the batched class steps its envs' models on (``BatchedScenario.physics``)
        self.physics = PhysicsThreads(threads)

    def _fresh(self) -> None:
        """The envs hold the state (the batch copied it back); a new batch is built at the next step."""
        if self._stepper is not None:
            self._stepper.scatter_all()
            self._stepper = None

    def reset(self, *, seed=None, options=None):
        self._fresh()
        return super().reset(seed=seed, options=options)

    def close_extras(self, **kwargs):
        self.physics.close()
        super().close_extras(**kwargs)

    def step(self, actions):
        if self.batched is not None and not self._autoreset_envs.any():
            if self._stepper is None and self.batched.fits(self.envs) is None:
                self._stepper = self.batched(self.envs)
                self._stepper.physics = self.physics
            if self._stepper is not None:
                return self._batched_step(actions)
        self._fresh()
        return self._step_each(actions)

    def _batched_step(self, actions):
        obs, rewards, terminated, truncated, infos = self._stepper.step(actions)
        if isinstance(infos, list):  # some env ended: each finished its step itself
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                self._fresh()
                for i, env in enumerate(self.envs):
                    if terminated[i] or truncated[i]:
                        final = {"final_obs": obs[i].copy(), "final_info": infos[i]}
                        o, reset_info = env.reset()
                        obs[i], infos[i] = o, {**final, **reset_info}
            infos = stack_infos(infos)
        self._autoreset_envs = terminated | truncated
        self._env_obs = list(obs)
        return obs, rewards, terminated, truncated, infos

    def _step_each(self, actions):
        mode, n = self.autoreset_mode, self.num_envs
        obs, infos = [None] * n, [None] * n
        rewards = np.zeros(n)
        terminated, truncated = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
        for i, env in enumerate(self.envs):
            if self._autoreset_envs[i]:
                if mode == AutoresetMode.NEXT_STEP:  # this step resets it: reward 0, not done
                    obs[i], infos[i] = env.reset()
                    continue
                if mode == AutoresetMode.DISABLED:
                    raise RuntimeError(f"env {i} of the batch has ended its episode: with autoreset_mode "
                                       "'Disabled', reset it (options={'reset_mask': mask}) before stepping")
            o, rewards[i], terminated[i], truncated[i], info = env.step(actions[i])
            if mode == AutoresetMode.SAME_STEP and (terminated[i] or truncated[i]):
                final = {"final_obs": o, "final_info": info}
                o, reset_info = env.reset()
                info = {**final, **reset_info}
            obs[i], infos[i] = o, info
        self._autoreset_envs = terminated | truncated
        self._env_obs = obs  # what a later reset with a reset_mask returns for the envs it leaves
        return np.stack(obs), rewards, terminated, truncated, stack_infos(infos)


def stack_infos(infos: list[dict]) -> dict:
    """Gymnasium's dict of arrays (``_key`` masks) for one info dict per env: what
    ``VectorEnv._add_info`` gives env by env, built key by key (the first env with a key sets its
    array's type: a number's dtype, an array's shape, else objects; ``final_obs`` is objects)."""
    n = len(infos)
    out = {}
    for key in dict.fromkeys(k for info in infos for k in info):
        where = [j for j, info in enumerate(infos) if key in info]
        values = [infos[j][key] for j in where]
        first = values[0]
        if key != "final_obs" and isinstance(first, dict):
            present = set(where)
            array = stack_infos([infos[j][key] if j in present else {} for j in range(n)])
        else:
            if key == "final_obs" or not (type(first) in (int, float, bool) or isinstance(first, (np.number,
                                                                                                 np.ndarray))):
                array = np.full(n, None, dtype=object)
                for j, v in zip(where, values, strict=True):  # one by one: a sequence stays one object
                    array[j] = v
            elif len(where) == n and not isinstance(first, np.ndarray):  # the usual case, in one call
                array = np.array(values, dtype=type(first))
            else:
                is_array = isinstance(first, np.ndarray)
                array = np.zeros((n, *(first.shape if is_array else ())),
                                 dtype=first.dtype if is_array else type(first))
                array[where] = values
        if len(where) == n:
            mask = np.ones(n, dtype=np.bool_)
        else:
            mask = np.zeros(n, dtype=np.bool_)
            mask[where] = True
        out[key], out[f"_{key}"] = array, mask
    return out


def _handle(venv: _Batch, command: str, args: tuple):
    """One request to a batch: what it returns is sent back to the parent."""
    if command not in ("step", "reset", "spaces"):  # it reads or changes the envs: they hold the state
        venv._fresh()
    if command == "step":
        return venv.step(args[0])
    if command == "reset":
        seeds, options = args
        return venv.reset(seed=seeds, options=options)
    if command == "call":
        name, a, kw = args
        return venv.call(name, *a, **kw)
    if command == "call_at":
        local, name, a, kw = args
        out = []
        for j in local:
            attr = getattr(venv.envs[j], name)
            out.append(attr(*a, **kw) if callable(attr) else attr)
        return out
    if command == "get_attr":
        return venv.get_attr(args[0])
    if command == "set_attr":
        name, values = args
        return venv.set_attr(name, values)
    if command == "render":
        return venv.render()
    if command == "spaces":
        return (venv.single_observation_space, venv.single_action_space, venv.metadata, venv.render_mode)
    raise ValueError(f"unknown request {command!r}")


def _worker(conn, env_class: type, n: int, env_kwargs: dict, autoreset_mode: str, threads: int) -> None:
    """A worker process: builds its batch, then answers requests until ``close`` (or the pipe ends)."""
    try:
        venv = _Batch(env_class, n, env_kwargs, autoreset_mode, threads)
        conn.send((True, None))
    except Exception as exc:  # a bad keyword: the parent raises it
        conn.send((False, _portable(exc)))
        conn.close()
        return
    codec = StepCodec()
    try:
        while True:
            try:
                _wait_for(conn)
                command, args = conn.recv()
            except EOFError:  # the parent has gone
                break
            if command == "step":
                args = StepCodec.unpack_actions(args)
            if command == "close":
                venv.close()
                conn.send((True, None))
                break
            try:
                answer = _handle(venv, command, args)
                conn.send((True, codec.encode(answer) if command == "step" else answer))
            except Exception as exc:
                conn.send((False, _portable(exc)))
    finally:
        conn.close()


#: how long a waiting process polls its pipe before it sleeps on it (s). On this project's machine
#: a process that sleeps between steps comes back slower (cold caches on its core): measured,
#: a worker's batch step took 4.0-4.5 ms after sleeping against 2.4 ms in a busy loop
SPIN_S = 0.002


def _wait_for(conn, spin_s: float | None = None) -> None:
    """Return when ``conn`` has a message: poll it for ``spin_s`` (default ``SPIN_S``), then block."""
    spin_s = SPIN_S if spin_s is None else spin_s
    if spin_s > 0:
        end = time.perf_counter() + spin_s
        while time.perf_counter() < end:
            if conn.poll():
                return
    conn.poll(None)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it pickles (to be raised in the parent as it is), else a RuntimeError with its text."""
    import pickle

    try:
        pickle.dumps(exc)
        return exc
    except Exception:
        return RuntimeError("".join(traceback.format_exception_only(type(exc), exc)).strip())


class StepCodec:
    """A worker's answer to a usual step (obs, rewards, terminated, truncated and ``ColumnInfos``:
    no env ended) through the pipe as the bytes of its arrays, each at an 8-byte offset of one
    buffer, and its layout (the arrays' dtypes and shapes, the infos' key paths), sent only when it
    differs from the last one sent. Pickling the answer itself cost 53-113 us a step on batches of
    8 (the SCARA, the cable robot, the 2R arm: numpy's pickling of ~20 small arrays) and loading it
    23-28 us; this costs a few us each way. Any other answer (an episode's end, an object leaf) is
    pickled as it is. One codec per side of a pipe: ``encode`` in the worker, ``decode`` in the
    parent, each keeping the layout in force. The other way, ``pack_actions`` / ``unpack_actions``
    send a step's actions as their bytes (pickling the array itself cost ~15 us more)."""

    @staticmethod
    def pack_actions(args: tuple) -> tuple:
        """A step request's arguments, ``(actions,)``, as (dtype, shape, bytes) when they are numbers."""
        a = args[0]
        if isinstance(a, np.ndarray) and not a.dtype.hasobject:
            return a.dtype.str, a.shape, a.tobytes()
        return args

    @staticmethod
    def unpack_actions(args: tuple) -> tuple:
        """``pack_actions``'s inverse: ``(actions,)``, a writable array."""
        if len(args) != 3:
            return args
        dtype, shape, data = args
        return (np.frombuffer(bytearray(data), dtype=dtype).reshape(shape),)

    def __init__(self):
        self.layout = None
        self._slices: list = []  # the layout's arrays: (dtype, count, byte offset, shape) each

    def encode(self, answer):
        infos = answer[4] if isinstance(answer, tuple) and len(answer) == 5 else None
        if not isinstance(infos, ColumnInfos):
            return answer
        arrays = [*answer[:4], *infos.arrays]
        if any(a.dtype.hasobject for a in arrays):
            return answer
        layout = (infos.n, infos.paths, tuple((a.dtype.str, a.shape) for a in arrays))
        chunks = []
        for a in arrays:
            b = a.tobytes()  # C order
            chunks.append(b)
            if len(b) % 8:
                chunks.append(bytes(8 - len(b) % 8))
        data = b"".join(chunks)
        if layout == self.layout:
            return _WIRE, None, data
        self.layout = layout
        return _WIRE, layout, data

    def decode(self, message):
        if not (isinstance(message, tuple) and len(message) == 3 and message[0] == _WIRE):
            return message  # a step's answer of another kind (a 5-tuple), pickled as it was
        _, layout, data = message
        if layout is not None:
            self.layout, self._slices, offset = layout, [], 0
            for dtype, shape in layout[2]:
                dtype = np.dtype(dtype)
                count = math.prod(shape)
                self._slices.append((dtype, count, offset, shape))
                offset += -(-count * dtype.itemsize // 8) * 8
        buffer = bytearray(data)  # writable arrays, as the pickled ones were
        arrays = [np.frombuffer(buffer, dtype=dtype, count=count, offset=offset).reshape(shape)
                  for dtype, count, offset, shape in self._slices]
        infos = ColumnInfos.__new__(ColumnInfos)
        infos.n, infos.paths, infos.arrays = self.layout[0], self.layout[1], arrays[4:]
        return (*arrays[:4], infos)


#: the mark of an answer in StepCodec's form (a string: it is the same after pickling)
_WIRE = "fo_envs.vector.step"


class _LocalBatch:
    """A batch in this process, with the remote batch's send/receive interface."""

    def __init__(self, env_class, n, env_kwargs, autoreset_mode, threads):
        self.venv = _Batch(env_class, n, env_kwargs, autoreset_mode, threads)
        self._result = None

    def send(self, command: str, *args) -> None:
        try:
            self._result = (True, _handle(self.venv, command, args))
        except Exception as exc:  # raised by receive(), as a worker's error is
            self._result = (False, exc)

    def receive(self):
        (ok, value), self._result = self._result, None
        if not ok:
            raise value
        return value

    def close(self) -> None:
        self.venv.close()


class _RemoteBatch:
    """A batch in a worker process, reached through a pipe."""

    def __init__(self, context, env_class, n, env_kwargs, autoreset_mode, threads, index: int):
        self.index = index
        self.codec = StepCodec()
        self._command = None  # the request the next answer is to
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker,
                                       args=(child, env_class, n, env_kwargs, autoreset_mode, threads),
                                       name=f"fo_envs-vector-{index}", daemon=True)
        self.process.start()
        child.close()

    def send(self, command: str, *args) -> None:
        if command == "step":
            args = StepCodec.pack_actions(args)
        self.conn.send((command, args))
        self._command = command

    def receive(self):
        try:
            _wait_for(self.conn)
            ok, value = self.conn.recv()
        except EOFError:
            raise RuntimeError(f"worker {self.index} of the vector env has died "
                               f"(exit code {self.process.exitcode})") from None
        if not ok:
            raise value
        return self.codec.decode(value) if self._command == "step" else value

    def close(self) -> None:
        if self.process.is_alive():
            try:
                self.send("close")
                self.receive()
            except (BrokenPipeError, EOFError, RuntimeError, OSError):
                pass
            self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join()
        self.conn.close()


class ControlledVectorEnv(VectorEnv):
    """``num_envs`` envs of ``env_class(**env_kwargs)`` in ``workers`` batches.

    ``workers`` counts this process: batch 0 steps here while the ``workers - 1`` worker processes
    step the others; 1 steps every env here. Default: 1 when the scenario's batched class steps
    faster in one process (``BatchedScenario.in_one_process``), else ``core.parallel.default_jobs()``
    (the machine's cores, or 1 inside a worker process so that pools never nest), at most
    ``num_envs``. Each batch's physics runs on ``threads = max(1, cores // workers)`` threads
    (``core.mjutil.PhysicsThreads``; a batched class that steps its envs' models in one call uses
    them). ``autoreset_mode`` is ``SyncVectorEnv``'s. ``context`` is the multiprocessing start method
    of the workers: None (the default) is the platform's, as for Gymnasium's ``AsyncVectorEnv``
    (``fork`` on Linux before Python 3.14); give ``"forkserver"`` or ``"spawn"`` from a process that
    runs threads (JAX, PyTorch), with the script's work under ``if __name__ == "__main__":`` as
    those methods need."""

    def __init__(self, env_class: type, num_envs: int, *, workers: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, context: str | None = None,
                 **env_kwargs):
        if not (isinstance(env_class, type) and issubclass(env_class, ControlledEnv)):
            raise TypeError(f"env_class must be a ControlledEnv subclass, got {env_class!r}")
        num_envs = _check_count("num_envs", num_envs)
        workers = _check_count("workers", workers, allow_none=True)
        cores = default_jobs()
        if workers is None:
            # one process (its physics on threads) when the scenario's batched class runs faster so
            # (BatchedScenario.in_one_process), else a process per core
            kw = check_keywords(env_class.params, env_kwargs, owner=env_class.__name__,
                                n_actuators=len(env_class.command_names))
            one = getattr(batched_class(env_class, kw), "in_one_process", False)
            workers = 1 if one else min(cores, num_envs)
        if workers > num_envs:
            raise ValueError(f"workers must be at most num_envs ({num_envs}): a worker steps at least one "
                             f"env; got workers={workers}")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of {[m.value for m in AutoresetMode]}, "
                             f"got {autoreset_mode!r}") from None
        if context is not None and context not in mp.get_all_start_methods():
            raise ValueError(f"context must be a start method of this platform: "
                             f"{mp.get_all_start_methods()}, got {context!r}")
        self.env_class = env_class
        self.num_envs = num_envs
        self.workers = workers
        self.autoreset_mode = mode
        self.sizes = batch_sizes(num_envs, workers)
        #: the physics threads of each batch: the cores the workers leave (``core.mjutil.PhysicsThreads``)
        self.threads = max(1, cores // workers)
        self._offsets = np.cumsum([0, *self.sizes]).tolist()
        self._batches: list = []
        self._ended = np.zeros(num_envs, bool)  # the envs whose last step ended an episode
        self.closed = False
        ctx = mp.get_context(context)
        try:
            # the workers first (they build their batches while this process builds batch 0)
            remote = [_RemoteBatch(ctx, env_class, n, env_kwargs, mode.value, self.threads, w)
                      for w, n in enumerate(self.sizes[1:], 1)]
            self._batches = [_LocalBatch(env_class, self.sizes[0], env_kwargs, mode.value, self.threads),
                             *remote]
            for batch in remote:
                batch.receive()  # built, or the error (e.g. a bad keyword) raised here
        except BaseException:
            for batch in locals().get("remote", ()):
                batch.close()
            self._close_batches()
            raise
        local = self._batches[0].venv
        self.single_observation_space = local.single_observation_space
        self.single_action_space = local.single_action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {**local.metadata, "autoreset_mode": mode}
        self.render_mode = local.render_mode

    @property
    def batched(self) -> str | None:
        """The name of the scenario's batched class stepping the batches (``core.batched``), or None
        (they step env by env: the scenario has none, or does not cover these keywords)."""
        cls = self._batches[0].venv.batched if self._batches else None
        return None if cls is None else cls.__name__

    def _request(self, command: str, per_batch_args: list[tuple] | None = None, only=None) -> dict:
        """Send ``command`` (with ``per_batch_args[w]``) to every batch (or those in ``only``): the
        workers first, then batch 0 runs here while they work; returns {batch: its answer}."""
        chosen = range(self.workers) if only is None else only
        for w in chosen:
            if w > 0:
                self._batches[w].send(command, *(per_batch_args[w] if per_batch_args else ()))
        if 0 in chosen:
            self._batches[0].send(command, *(per_batch_args[0] if per_batch_args else ()))
        # every batch's answer is taken before an error is raised: a pipe left holding one would
        # answer the next request
        answers, error = {}, None
        for w in chosen:
            try:
                answers[w] = self._batches[w].receive()
            except Exception as exc:
                error = error or exc
        if error is not None:
            raise error
        return answers

    def _slice(self, values, w: int):
        return values[self._offsets[w]:self._offsets[w + 1]]

    # ---- Gymnasium VectorEnv API ---------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"If seeds are passed as a list the length must match num_envs={self.num_envs} "
                             f"but got length={len(seeds)}.")
        mask = None
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = options.pop("reset_mask")
            if not isinstance(mask, np.ndarray):
                raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
            if mask.shape != (self.num_envs,):
                raise ValueError(f"`options['reset_mask']` must have shape `({self.num_envs},)`, "
                                 f"got {mask.shape}")
            if mask.dtype != np.bool_:
                raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
            if not np.any(mask):
                raise ValueError("`options['reset_mask']` must contain a boolean array with at least one "
                                 f"True value, got reset_mask={mask}")
        if mask is None:
            results = self._request("reset", [(self._slice(seeds, w), options) for w in range(self.workers)])
        else:  # only the batches with an env to reset; each gets its part of the mask
            only = [w for w in range(self.workers) if self._slice(mask, w).any()]
            args = [(self._slice(seeds, w), {**(options or {}), "reset_mask": self._slice(mask, w)})
                    for w in range(self.workers)]
            results = self._request("reset", args, only=only)
        self._ended = np.zeros(self.num_envs, bool) if mask is None else self._ended & ~mask
        # a batch not reset keeps its last observation
        obs = np.concatenate([results[w][0] if w in results else self._slice(self._last_obs, w)
                              for w in range(self.workers)])
        self._last_obs = obs
        infos = merge_infos([results[w][1] if w in results else {} for w in range(self.workers)], self.sizes)
        return obs.copy(), infos

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape[:1] != (self.num_envs,):
            raise ValueError(f"actions must have one row per env: shape ({self.num_envs}, "
                             f"{', '.join(map(str, self.single_action_space.shape))}), got {actions.shape}")
        if self.autoreset_mode == AutoresetMode.DISABLED and self._ended.any():
            raise RuntimeError(f"envs {np.flatnonzero(self._ended).tolist()} of the batch have ended their "
                               "episodes: with autoreset_mode 'Disabled', reset them "
                               "(reset(options={'reset_mask': mask})) before stepping")
        results = self._request("step", [(self._slice(actions, w),) for w in range(self.workers)])
        parts = [results[w] for w in range(self.workers)]
        columns = [p[4] for p in parts]  # ColumnInfos from a batched step in which no env ended
        joined = ColumnInfos.join(columns) if all(isinstance(c, ColumnInfos) for c in columns) else None
        infos = joined.to_dict() if joined is not None else merge_infos(
            [c.to_dict() if isinstance(c, ColumnInfos) else c for c in columns], self.sizes)
        obs = np.concatenate([p[0] for p in parts])
        terminated, truncated = np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts])
        self._last_obs = obs
        self._ended = terminated | truncated
        return obs.copy(), np.concatenate([p[1] for p in parts]), terminated, truncated, infos

    def call(self, name: str, *args, **kwargs) -> tuple:
        results = self._request("call", [(name, args, kwargs)] * self.workers)
        return tuple(r for w in range(self.workers) for r in results[w])

    def call_at(self, indices, name: str, *args, **kwargs) -> list:
        """``call`` on the envs at ``indices`` only, in that order (SB3's ``env_method``)."""
        indices = [int(i) for i in indices]
        bad = [i for i in indices if not 0 <= i < self.num_envs]
        if bad:
            raise IndexError(f"env indices {bad} out of range: the batch has envs 0..{self.num_envs - 1}")
        where = {i: int(np.searchsorted(self._offsets, i, side="right")) - 1 for i in indices}
        local = [[i - self._offsets[w] for i in indices if where[i] == w] for w in range(self.workers)]
        only = [w for w in range(self.workers) if local[w]]
        results = self._request("call_at", [(local[w], name, args, kwargs) for w in range(self.workers)],
                                only=only)
        taken = {w: iter(results[w]) for w in only}
        return [next(taken[where[i]]) for i in indices]

    def get_attr(self, name: str) -> tuple:
        results = self._request("get_attr", [(name,)] * self.workers)
        return tuple(r for w in range(self.workers) for r in results[w])

    def set_attr(self, name: str, values) -> None:
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"values must be a list or tuple of length num_envs={self.num_envs}, "
                             f"got length {len(values)}")
        self._request("set_attr", [(name, list(self._slice(values, w))) for w in range(self.workers)])

    def render(self) -> tuple:
        results = self._request("render")
        return tuple(f for w in range(self.workers) for f in results[w])

    def close_extras(self, **kwargs) -> None:
        self._close_batches()

    def _close_batches(self) -> None:
        for batch in self._batches:
            try:
                batch.close()
            except Exception as exc:  # closing the others matters more
                print(f"fo_envs vector env: closing a batch failed: {exc}", file=sys.stderr)
        self._batches = []

    def __repr__(self) -> str:
        return (f"ControlledVectorEnv({self.env_class.__name__}, num_envs={self.num_envs}, "
                f"workers={self.workers})")


def merge_infos(parts: list[dict], sizes: list[int]) -> dict:
    """One Gymnasium info dict (arrays of ``sum(sizes)``, ``_key`` masks) from one per batch; a key a
    batch lacks is filled as ``SyncVectorEnv`` fills an env that lacks it: 0 / False / None, mask False."""
    if len(parts) == 1:
        return parts[0]
    keys = list(dict.fromkeys(k for p in parts for k in p))
    out = {}
    for key in keys:
        values = [p.get(key) for p in parts]
        present = next(v for v in values if v is not None)
        if isinstance(present, dict):
            out[key] = merge_infos([v if v is not None else {} for v in values], sizes)
            continue
        filled = [v if v is not None else _missing(present, n) for v, n in zip(values, sizes, strict=True)]
        out[key] = np.concatenate(filled).astype(present.dtype, copy=False)
    return out


def _missing(like: np.ndarray, n: int) -> np.ndarray:
    """Gymnasium's entries for n envs without a key, in an array like ``like``: zeros (False), or
    None in an object array."""
    if like.dtype == object:
        return np.full(n, None, dtype=object)
    return np.zeros((n, *like.shape[1:]), dtype=like.dtype)


def make_vector_env(entry_point: str, num_envs: int = 1, **kwargs) -> ControlledVectorEnv:
    """The ``vector_entry_point`` of every fo_envs id: ``entry_point`` is the env class's
    ``"module:Class"``; ``kwargs`` are the env's keywords, with the vector env's ``workers``,
    ``autoreset_mode`` and ``context`` (``gym.make_vec`` passes them all as keywords)."""
    from gymnasium.envs.registration import load_env_creator

    vector_keys = {k: kwargs.pop(k) for k in ("workers", "autoreset_mode", "context") if k in kwargs}
    # gym.make_vec adds an id's max_episode_steps when it has one; ours have none (each env ends its
    # own episode at its duration, fo_envs.registry), so a value here is a user's
    if "max_episode_steps" in kwargs:
        raise TypeError("fo_envs envs end their own episodes at their duration (s): pass duration=..., "
                        f"not max_episode_steps={kwargs['max_episode_steps']!r}")
    return ControlledVectorEnv(load_env_creator(entry_point), num_envs, **vector_keys, **kwargs)
