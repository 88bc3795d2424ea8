"""The ``fo-envs`` command line.

::

    fo-envs list
    fo-envs eval ENV_ID --policy NAME_OR_PATH [--task paper|benchmark] [--split test | --seed S]
                 [--episodes N] [--out DIR] [--env-kwarg key=value ...]
    fo-envs leaderboard DIR [--plot] [--json]
    fo-envs train ENV_ID [--algo sac|td3|ppo|sbx_sac] [--recipe FILE] [--base NAME] [--steps N]
                 [--seed S | --seeds K ... [--jobs N]] [--out DIR]
    fo-envs reproduce (SCENARIO | --all) [--summary] [--jobs N] [--json] [--out DIR] [--quick]
    fo-envs bench [ENV_ID | --all] [--steps N] [--vector N [--rounds K]] [--json]
    fo-envs sweep CONFIG --out DIR [--backend local|ray] [--workers N] [--address ADDR]
                 [--search optuna --trials N]

``baselines`` and ``agents`` are imported inside the subcommands, so importing
``fo_envs`` never needs them. Bad input exits with status 2 and a message.
"""

from __future__ import annotations

import argparse
import ast
import json
import shlex
import sys
from collections.abc import Sequence

from fo_envs.registry import ENVS

PROG = "fo-envs"
ALGOS = ("sac", "td3", "ppo", "sbx_sac")  # sbx_sac: SBX's SAC in JAX (the jax extra)


def _parse_value(text: str):
    """``key=value`` values: JSON, else a Python literal, else the string itself."""
    for parse in (json.loads, ast.literal_eval):
        try:
            return parse(text)
        except (ValueError, SyntaxError, TypeError):
            continue
    return text


def _env_kwargs(parser: argparse.ArgumentParser, items: Sequence[str] | None) -> dict:
    out = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip().isidentifier():
            parser.error(f"--env-kwarg expects key=value (e.g. payload_mass=0.5), got {item!r}")
        out[key.strip()] = _parse_value(value)
    return out


def _check_env_id(parser: argparse.ArgumentParser, env_id: str) -> None:
    if env_id not in ENVS:
        parser.error(f"unknown env id {env_id!r}; valid: {', '.join(ENVS)}")


def _version() -> str:
    """The installed distribution's version (what pip reports), else the source tree's."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fo-envs")
    except PackageNotFoundError:
        from fo_envs import __version__

        return f"{__version__} (not installed)"


def _scenarios() -> list[str]:
    """Scenarios ``reproduce`` knows (from ``fo_envs.reproduce.SCENARIOS``, else the registry)."""
    try:
        from fo_envs.reproduce import SCENARIOS

        return list(SCENARIOS)
    except ImportError:
        return list(dict.fromkeys(spec.scenario for spec in ENVS.values()))


# ---- subcommands ---------------------------------------------------------------------
def cmd_list(args, parser) -> int:
    rows = [("env id", "controllers", "default", "scenario", "paper")]
    for s in ENVS.values():
        rows.append((s.env_id, ", ".join(s.controllers), s.default_controller, s.scenario, s.paper))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]) - 1)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r[:-1], widths, strict=True)) + "  " + r[-1])
    return 0


def cmd_eval(args, parser) -> int:
    _check_env_id(parser, args.env_id)
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.video_episodes < 1:
        parser.error(f"--video-episodes must be >= 1, got {args.video_episodes}")
    kwargs = _env_kwargs(parser, args.env_kwarg)
    from baselines.leaderboard import aggregate, format_table
    from baselines.runner import RESULTS_FILE, evaluate

    if args.video is not None:
        from baselines.video import require_moviepy

        try:
            require_moviepy()  # before the evaluation, not after it
        except ImportError as exc:
            parser.error(str(exc))

    try:
        rows = evaluate(args.env_id, args.policy, episodes=args.episodes, seed=args.seed,
                        env_kwargs=kwargs, out_dir=args.out, progress=not args.no_progress,
                        task=args.task, split=args.split)
    except (ValueError, TypeError) as exc:  # bad policy name, env kwarg, task, split or model
        parser.error(str(exc))
    for board, data in aggregate(rows).items():
        print(format_table(board, data))
    print(f"wrote {len(rows)} rows to {args.out}/{RESULTS_FILE} (replacing earlier rows of the same "
          f"policy, env kwargs and seeds)")
    if args.video is not None:
        from baselines.video import record_episodes

        video_kwargs = kwargs if args.task is None else {**kwargs, "task": args.task}
        for path in record_episodes(args.env_id, args.policy, args.video, episodes=args.video_episodes,
                                    seed=rows[0]["eval_seed"], env_kwargs=video_kwargs):
            print(f"wrote {path}")
    return 0


def cmd_leaderboard(args, parser) -> int:
    from baselines.leaderboard import leaderboard

    try:
        leaderboard(args.dir, plot=args.plot, as_json=args.json)
    except ValueError as exc:
        parser.error(str(exc))
    return 0


def cmd_train(args, parser) -> int:
    _check_env_id(parser, args.env_id)
    spec = ENVS[args.env_id]
    if args.base is not None and args.base not in spec.controllers:
        parser.error(f"unknown --base {args.base!r} for {args.env_id}; valid: {', '.join(spec.controllers)}")
    if args.steps is not None and args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if args.eval_freq is not None and args.eval_freq < 1:
        parser.error(f"--eval-freq must be >= 1, got {args.eval_freq}")
    if args.log_every < 1:
        parser.error(f"--log-every must be >= 1, got {args.log_every}")
    if args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    if args.n_envs < 1:
        parser.error(f"--n-envs must be >= 1, got {args.n_envs}")
    try:
        from agents.multiseed import train_seeds
        from agents.recipes import load_recipe
        from agents.train import train
    except ImportError as exc:
        print(f"{PROG} train: training needs the agents package and stable-baselines3 "
              f"(pip install -e '.[train]'): {exc}", file=sys.stderr)
        return 1
    try:
        recipe = load_recipe(args.algo, args.env_id, args.recipe)  # a bad recipe is a usage error
    except ValueError as exc:
        parser.error(str(exc))
    # the flags given override the recipe's values; base and steps are resolved here, for the log
    base = args.base or recipe.base or spec.default_controller
    steps = args.steps if args.steps is not None else recipe.n_timesteps
    extra = {"eval_freq": args.eval_freq, "reward_scale": args.reward_scale, "recipe": args.recipe,
             "n_envs": args.n_envs if args.n_envs != 1 else None}
    extra = {"base": base, "steps": steps, **{k: v for k, v in extra.items() if v is not None}}
    kwargs = _env_kwargs(parser, args.env_kwarg) or None
    try:
        if args.seeds is not None:
            results = train_seeds(args.env_id, algo=args.algo, seeds=args.seeds, jobs=args.jobs,
                                  out_root=args.out, env_kwargs=kwargs, log_every=args.log_every,
                                  command=args.command_line, **extra)
            return 0 if all(r["status"] == "ok" for r in results) else 1
        path = train(args.env_id, algo=args.algo, seed=args.seed, out_dir=args.out, env_kwargs=kwargs,
                     progress=True, command=args.command_line, log_every=args.log_every, **extra)
    except ValueError as exc:
        parser.error(str(exc))
    except ImportError as exc:  # e.g. --algo sbx_sac without the jax extra
        print(f"{PROG} train: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:  # train() has removed what the run wrote
        print(f"{PROG} train: interrupted; {args.out} is as it was before the run", file=sys.stderr)
        return 130
    print(f"saved {path}")
    return 0


def cmd_reproduce(args, parser) -> int:
    scenarios = _scenarios()
    if args.all == (args.scenario is not None):
        parser.error("give one SCENARIO or --all, not " + ("both" if args.all else "neither")
                     + f"; scenarios: {', '.join(scenarios)}")
    if args.scenario is not None and args.scenario not in scenarios:
        parser.error(f"unknown scenario {args.scenario!r}; valid: {', '.join(scenarios)}")
    if args.jobs is not None and args.jobs < 1:
        parser.error(f"--jobs must be >= 1, got {args.jobs}")
    from fo_envs import reproduce

    if args.all or args.summary:  # the claims of one or all reproductions, counted per paper
        result = reproduce.run_all(None if args.all else [args.scenario], quick=args.quick,
                                   out_dir=args.out, jobs=args.jobs)
        reproduce.print_all(result, as_json=args.json, summary_only=args.summary)
        return 0
    result = reproduce.run(args.scenario, as_json=args.json, out_dir=args.out, quick=args.quick)
    return result if isinstance(result, int) and not isinstance(result, bool) else 0


def cmd_bench(args, parser) -> int:
    if args.all and args.env_id is not None:
        parser.error(f"give an ENV_ID or --all, not both (got {args.env_id!r} and --all)")
    env_id = args.env_id or "fo_envs/ScaraTracking-v0"
    _check_env_id(parser, env_id)
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    from fo_envs import bench

    if args.vector is not None:
        if args.vector < 1:
            parser.error(f"--vector must be >= 1 (the number of envs), got {args.vector}")
        if args.rounds < 1:
            parser.error(f"--rounds must be >= 1, got {args.rounds}")
        bench.run_vector(args.vector, steps=args.steps, as_json=args.json,
                         env_ids=None if args.all else [env_id], rounds=args.rounds)
    elif args.all:
        bench.run_all(steps=args.steps, as_json=args.json)
    else:
        bench.run(env_id, steps=args.steps, as_json=args.json)
    return 0


def cmd_sweep(args, parser) -> int:
    from baselines.sweep import load_config, run_sweep

    try:
        config = load_config(args.config, search=args.search, trials=args.trials)
        result = run_sweep(config, args.out, backend=args.backend, workers=args.workers,
                           address=args.address, progress=not args.no_progress)
    except ValueError as exc:  # a bad config (SweepConfigError), an unwritable --out, a bad --workers
        parser.error(str(exc))
    print(f"sweep {config['name']}: {result['ran']} trials run, {result['skipped']} already in {args.out}, "
          f"{result['failed']} failed; {len(result['rows'])} rows in {args.out}/results.jsonl"
          + (f"; best trial: {result['best']}" if result["best"] else ""))
    return 1 if result["failed"] else 0


# ---- parser --------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ids = ", ".join(ENVS)
    parser = argparse.ArgumentParser(
        prog=PROG, description="Gymnasium robot-control envs from published papers.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}",
                        help="print the installed fo-envs version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser("list", help="env ids, their classical controllers and papers")
    p.set_defaults(func=cmd_list, subparser=p)

    p = sub.add_parser("eval", help="evaluate a policy; write its rows to DIR/results.jsonl")
    p.add_argument("env_id", metavar="ENV_ID", help=f"one of: {ids}")
    p.add_argument("--policy", required=True, metavar="NAME_OR_PATH",
                   help="a classical controller (see `list`), zero, random, or an SB3 model .zip")
    p.add_argument("--task", choices=("paper", "benchmark"), default=None,
                   help="the env's task: paper (its default: the paper's case) or benchmark (conditions "
                        "drawn per episode; a model's sidecar may set it)")
    p.add_argument("--split", choices=("test",), default=None,
                   help="run the benchmark's test episodes fo_envs.core.seeds.test_seeds(N) (the default "
                        "for --task benchmark without --seed)")
    p.add_argument("--episodes", type=int, default=None, metavar="N",
                   help="number of episodes (default: 20 with --split test, else 5; a benchmark board "
                        "with fewer than 20 says so)")
    p.add_argument("--seed", type=int, default=None,
                   help="episodes use seeds SEED .. SEED+N-1 (default: 0; not with --split)")
    p.add_argument("--out", default="runs", metavar="DIR",
                   help="results directory (default: runs); a row replaces the row there with the "
                        "same env, policy, env kwargs and seed")
    p.add_argument("--env-kwarg", action="append", metavar="KEY=VALUE",
                   help="env keyword argument (JSON or Python literal values), repeatable")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--video", default=None, metavar="DIR",
                   help="also write MP4 videos of the first episodes (same seeds) to DIR "
                        "(needs the video extra: pip install -e '.[video]')")
    p.add_argument("--video-episodes", type=int, default=1, metavar="N",
                   help="how many episodes --video records (default: 1)")
    p.set_defaults(func=cmd_eval, subparser=p)

    p = sub.add_parser("leaderboard", help="tables (and plots) of the results under DIR")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("--plot", action="store_true",
                   help="write DIR/leaderboard_<board>.png (return vs ICE), DIR/tradeoff_<board>.png "
                        "(ISE vs ICE, Pareto front) and DIR/summary.png (normalised scores)")
    p.add_argument("--json", action="store_true",
                   help="print a JSON list, one object per (board, policy): env_id, policy, policy_kind, "
                        "n_train_seeds, n_episodes, reward_iqm, reward_ci, ice_mean, ice_ci, violation_rate, "
                        "score_iqm, score_ci, p_improve, ... (see baselines.leaderboard.aggregate)")
    p.set_defaults(func=cmd_leaderboard, subparser=p)

    p = sub.add_parser("train", help="train a residual agent (Stable-Baselines3) from its recipe",
                       description="Train a residual agent. The defaults come from the env's entry in the "
                                   "recipe file agents/hyperparams/<algo>.yml; flags given override them.")
    p.add_argument("env_id", metavar="ENV_ID", help=f"one of: {ids}")
    p.add_argument("--algo", choices=ALGOS, default="sac", help="default: %(default)s")
    p.add_argument("--recipe", default=None, metavar="FILE",
                   help="recipe file in rl-zoo3's format (default: agents/hyperparams/<algo>.yml)")
    p.add_argument("--base", default=None, metavar="NAME",
                   help="classical controller under the residual (default: the recipe's, else the env's "
                        "default, see `list`)")
    p.add_argument("--steps", type=int, default=None,
                   help="environment steps to train for (default: the recipe's n_timesteps)")
    seeds = p.add_mutually_exclusive_group()
    seeds.add_argument("--seed", type=int, default=0,
                       help="training seed 0..9999 of the model; env resets use its own training-env seeds "
                            "(default: %(default)s)")
    seeds.add_argument("--seeds", type=int, nargs="+", default=None, metavar="K",
                       help="several training seeds: each trains into OUT/<env name>/<algo>/seed<K>/ "
                            "(default: one run, --seed)")
    p.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="with --seeds: runs at once, one process each (default: %(default)s)")
    p.add_argument("--out", default="runs/agents", metavar="DIR", help="default: runs/agents")
    p.add_argument("--eval-freq", type=int, default=None, metavar="STEPS",
                   help="validate every STEPS steps and at the end; the saved model is the best checkpoint "
                        "on the validation seeds (default: the recipe's eval_freq)")
    p.add_argument("--n-envs", type=int, default=1, metavar="N",
                   help="train on N envs at once, in the native vector env (gym.make_vec; one batch "
                        "per core, all in the run's own process inside a --jobs pool); env w starts "
                        "from the run's training-env seed + w. SB3 counts the recipe's train_freq / "
                        "gradient_steps (SAC, TD3) and n_steps (PPO) per vector step: with N envs a SAC "
                        "recipe makes 1/N of its gradient steps per transition, and a PPO rollout holds "
                        "N x n_steps (default: %(default)s)")
    p.add_argument("--log-every", type=int, default=1000, metavar="STEPS",
                   help="log the mean reward per step, the mean episode return and the ETA every STEPS "
                        "steps (default: %(default)s)")
    p.add_argument("--env-kwarg", action="append", metavar="KEY=VALUE",
                   help="env keyword argument for training, over the recipe's env_kwargs (recorded in the "
                        "model's sidecar), repeatable")
    p.add_argument("--reward-scale", type=float, default=None, metavar="X",
                   help="the learner sees X * reward (default: the recipe's reward_scale)")
    p.set_defaults(func=cmd_train, subparser=p)

    p = sub.add_parser("reproduce", help="run a paper's case; its numbers beside ours")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?",
                   help=f"one of: {', '.join(_scenarios())}")
    p.add_argument("--all", action="store_true",
                   help="run every reproduction (over --jobs processes); print every claim, then "
                        "the summary")
    p.add_argument("--summary", action="store_true",
                   help="print only the claims' summary per paper: how many hold, values within "
                        "10 %% / 25 %%")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="processes for --all/--summary (default: the number of cores)")
    p.add_argument("--json", action="store_true",
                   help="print the result (the paper's numbers and ours) as one JSON object, not tables")
    p.add_argument("--out", default="runs/reproduce", metavar="DIR", help="default: runs/reproduce")
    p.add_argument("--quick", action="store_true", help="a shorter run (for smoke tests)")
    p.set_defaults(func=cmd_reproduce, subparser=p)

    p = sub.add_parser("bench", help="env steps/s against bare MuJoCo physics")
    p.add_argument("env_id", metavar="ENV_ID", nargs="?", default=None,
                   help=f"one of: {ids} (default: fo_envs/ScaraTracking-v0)")
    p.add_argument("--all", action="store_true",
                   help="every registered env in one run: a table (env, env steps/s, bare physics "
                        "steps/s, ratio); with --json one JSON object per env and line")
    p.add_argument("--steps", type=int, default=3000, help="steps to time (default: %(default)s)")
    p.add_argument("--vector", type=int, default=None, metavar="N",
                   help="time the native vector env of N envs (gym.make_vec) against one env instead, "
                        "in its default layout and the other one (one process with its physics on "
                        "threads, a worker process per core; with --all: every env; default: no "
                        "vector env)")
    p.add_argument("--rounds", type=int, default=3,
                   help="with --vector: interleaved rounds of one env and the vector envs, medians "
                        "(default: %(default)s)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"env_steps_per_s", "physics_only_steps_per_s", "ratio"} '
                        "instead of the text report")
    p.set_defaults(func=cmd_bench, subparser=p)

    p = sub.add_parser("sweep", help="run a study (gain grid, seeds, recipes, Optuna search) from YAML",
                       description="Run the trials of a sweep config (sweeps/*.yaml; format in "
                                   "baselines/sweep.py) into DIR/results.jsonl, skipping trials already in "
                                   "DIR (DIR/trials/<hash>.json).")
    p.add_argument("config", metavar="CONFIG", help="a sweep config, e.g. sweeps/smoke.yaml")
    p.add_argument("--out", required=True, metavar="DIR", help="results directory (resumable)")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: a process pool (default); ray: Ray Tune trials (pip install -e '.[ray]')")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="trials at once (default: the machine's cores)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="with --backend ray: join this Ray cluster (e.g. auto, or ray://head:10001)")
    p.add_argument("--search", choices=("optuna",), default=None,
                   help="run the config's search: section as an Optuna study on the validation episodes")
    p.add_argument("--trials", type=int, default=None, metavar="N",
                   help="with --search: how many trials the study runs (default: the config's)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep, subparser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = shlex.join([PROG, *argv])
    return args.func(args, args.subparser)  # errors print the subcommand's usage


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
