"""Run one recipe for several training seeds: ``fo-envs train ENV --algo sac --seeds 0 1 2 3 4 --jobs 2``.

Each seed trains into ``<out>/<env name>/<algo>/seed<k>/`` (through :func:`agents.train.train`,
so each run stages and selects its checkpoint on its own) in a worker process; up to ``jobs``
run at once (torch with one thread each: the machine has 2 cores). A run's output (SB3's
table, the reward log) goes to ``<out>/<env name>/<algo>/seed<k>.log`` while it runs; this
process prints one line when a run starts and when it ends, and a summary at the end. A
failed seed is reported with its error and does not stop the others.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any


def run_dir(out_root: str | Path, env_id: str, algo: str, seed: int) -> Path:
    """``<out_root>/<env name>/<algo>/seed<k>``."""
    return Path(out_root) / env_id.split("/")[-1] / algo / f"seed{seed}"


def _run_one(env_id: str, algo: str, seed: int, out: str, log: str, kwargs: dict[str, Any]) -> dict[str, Any]:
    """One seed in a worker process: its stdout/stderr to ``log``; never raises (the error is returned)."""
    t0 = time.time()
    with open(log, "w", buffering=1) as fh, contextlib.redirect_stdout(fh), contextlib.redirect_stderr(fh):
        try:
            from agents.train import train_model

            _, path, sidecar = train_model(env_id, algo=algo, seed=seed, out_dir=out, progress=False,
                                           **kwargs)
            val = sidecar["validation"]
            best = next(c for c in val["checkpoints"] if c["step"] == val["selected_step"])
            return {"seed": seed, "status": "ok", "path": str(path), "wall_s": time.time() - t0,
                    "selected_step": val["selected_step"], "validation_mean_return": best["mean_return"]}
        except BaseException as exc:  # noqa: BLE001 - reported, the other seeds go on
            traceback.print_exc()
            return {"seed": seed, "status": "failed", "error": f"{type(exc).__name__}: {exc}",
                    "wall_s": time.time() - t0}


def train_seeds(env_id: str, algo: str = "sac", seeds=(0, 1, 2, 3, 4), jobs: int = 1,
                out_root: str | Path = "runs/agents", print_fn=print, **kwargs) -> list[dict[str, Any]]:
    """Train ``seeds`` (training seeds) with up to ``jobs`` processes; return one summary per seed.

    ``kwargs`` go to :func:`agents.train.train_model` (``steps``, ``base``, ``recipe``, ...).
    Each summary has ``seed``, ``status`` (``"ok"`` or ``"failed"``), ``wall_s`` and either
    ``path``, ``selected_step``, ``validation_mean_return`` or ``error``.
    """
    from fo_envs.core.seeds import assert_role

    seeds = [assert_role(s, "train") for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct training seeds, at least one; got {seeds}")
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be a positive integer, got {jobs!r}")
    # fail fast on a bad recipe or argument, before starting any process
    from agents.recipes import load_recipe

    load_recipe(algo, env_id, kwargs.get("recipe"))
    # forkserver/spawn, never fork: a forked torch or MuJoCo state is not safe
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                                      else "spawn")
    results = []
    with ProcessPoolExecutor(max_workers=min(jobs, len(seeds)), mp_context=ctx) as pool:
        futures = {}
        for seed in seeds:
            out = run_dir(out_root, env_id, algo, seed)
            out.parent.mkdir(parents=True, exist_ok=True)
            log = out.parent / f"seed{seed}.log"
            futures[pool.submit(_run_one, env_id, algo, seed, str(out), str(log), kwargs)] = seed
            print_fn(f"seed {seed}: queued -> {out} (log: {log})")
        for future in as_completed(futures):
            result = future.result()
            results.append(result)
            if result["status"] == "ok":
                print_fn(f"seed {result['seed']}: done in {result['wall_s']:.0f} s, selected step "
                         f"{result['selected_step']} (mean validation return "
                         f"{result['validation_mean_return']:.6g})")
            else:
                print_fn(f"seed {result['seed']}: FAILED after {result['wall_s']:.0f} s: {result['error']}")
    results.sort(key=lambda r: seeds.index(r["seed"]))
    print_fn(format_summary(env_id, algo, results))
    return results


def format_summary(env_id: str, algo: str, results: list[dict[str, Any]]) -> str:
    ok = [r for r in results if r["status"] == "ok"]
    lines = [f"{env_id} {algo}: {len(ok)} of {len(results)} seeds trained",
             f"{'seed':>6}  {'status':8} {'wall s':>7}  {'selected':>9}  {'val. return':>12}  path / error"]
    for r in results:
        if r["status"] == "ok":
            lines.append(f"{r['seed']:>6}  {'ok':8} {r['wall_s']:>7.0f}  {r['selected_step']:>9}  "
                         f"{r['validation_mean_return']:>12.6g}  {r['path']}")
        else:
            lines.append(f"{r['seed']:>6}  {'FAILED':8} {r['wall_s']:>7.0f}  {'':>9}  {'':>12}  {r['error']}")
    return "\n".join(lines)
