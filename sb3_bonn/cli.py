"""The ``sb3-bonn`` command line: train and evaluate BONN and R-PG, hyperparameters from YAML."""

from __future__ import annotations

import argparse
import ast
import json
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_bonn.benchmark import TABLE1_ALGOS
from sb3_bonn.bonn import BONN
from sb3_bonn.common.callbacks import ProgressLine
from sb3_bonn.common.evaluation import evaluate, evaluation_seed
from sb3_bonn.zoo import ALGOS, load_model, make_env_source, parse_policy_kwargs, train
from sb3_bonn.zoo.command import SCRIPTS as ZOO_SCRIPTS


def parse_low_level(values: Sequence[str] | None) -> list[int] | list[str] | None:
    """
    ``--low-level`` values: indices when they are all integers, keys otherwise.

    :param values: the flag's values (``None`` or empty: blind).
    """
    if not values:
        return None
    try:
        return [int(v) for v in values]
    except ValueError:
        return list(values)


def step_count(text: str) -> int:
    """
    A ``--timesteps`` value: an integer, also written as ``1e6`` the way the YAML files write it.

    :param text: the flag's text.
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of steps: {text!r}") from None
    if not value.is_integer() or value < 1:
        raise argparse.ArgumentTypeError(f"a number of steps must be a whole number >= 1, got {text!r}")
    return int(value)


def count(minimum: int) -> Callable[[str], int]:
    """
    An argparse type: a whole number ``>= minimum`` (a count of threads, episodes, seeds, ...).

    :param minimum: the smallest value accepted.
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


# Keywords with a flag of their own: they choose the file's variant and the evaluation, so a
# ``--set`` of them would train one setting under the name of another.
FLAGGED = {"acquisition_cost": "--acquisition-cost", "low_level": "--low-level", "seed": "--seed", "n_envs": "--n-envs",
           "tensorboard_log": "--tensorboard-log", "n_timesteps": "--timesteps", "policy": "the file's policy",
           "epsilon": "--epsilon"}  # fmt: skip


def parse_setting(text: str) -> tuple[str, Any]:
    """
    A ``--set NAME=VALUE`` item: a constructor keyword and its value, a Python literal, a
    ``dict(...)`` as in the YAML files' ``policy_kwargs``, or else the text itself (``lin_0.03``).

    :param text: the flag's ``NAME=VALUE`` text.
    """
    name, sep, value = text.partition("=")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"a setting is NAME=VALUE with NAME a keyword, got {text!r}")
    if name in FLAGGED:
        raise argparse.ArgumentTypeError(f"{name} is not a --set keyword: use {FLAGGED[name]}")
    if value.startswith("dict("):
        return name, parse_policy_kwargs(value)
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return name, value


def format_result(result: dict[str, float]) -> str:
    """
    A readable table of an evaluation.

    :param result: the numbers of :func:`~sb3_bonn.evaluate`.
    """
    width = max(len(k) for k in result)
    return "\n".join(f"{k:<{width}}  {v:10.3f}" for k, v in result.items())


def _add_env_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="environment id")
    parser.add_argument(
        "--low-level", nargs="+", metavar="KEY_OR_INDEX", help="observation keys or indices that go to x (default: blind)"
    )
    parser.add_argument("--epsilon", type=float, default=0.0, help="probability that an action is replaced by a random one")


def add_settings_flag(parser: argparse.ArgumentParser) -> None:
    """
    The ``--set NAME=VALUE ...`` flag (:func:`parse_setting`), of ``train`` and of the tuning script.

    :param parser: the parser to add it to.
    """
    parser.add_argument("--set", nargs="+", action="extend", type=parse_setting, default=[], metavar="NAME=VALUE",
                        help="constructor keywords over the file's (policy_kwargs=dict(...) merged into the file's; "
                             "repeated --set adds to the earlier)")  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-bonn", description=__doc__)
    parser.add_argument("--threads", type=count(1), default=1, help="torch threads (1 is fastest for these networks)")
    parser.add_argument("--traceback", action="store_true", help="on an error, the full traceback rather than one line")
    sub = parser.add_subparsers(dest="command", required=True)

    tr = sub.add_parser("train", help="train BONN or R-PG")
    tr.add_argument("--algo", choices=sorted(ALGOS), required=True, help="recurrent_ppo: sb3-contrib's, as a peer")
    tr.add_argument("--acquisition-cost", type=float, help="lambda, the cost of acquiring y (BONN)")
    tr.add_argument("--target-obs-rate", type=float,
                    help="BONN: keep acquisitions / steps at this rate, lambda moved by a Lagrange multiplier from 0 "
                         "(replaces the file's lambda schedule; not in the paper)")  # fmt: skip
    _add_env_flags(tr)
    tr.add_argument("--n-envs", type=count(1))
    tr.add_argument("--timesteps", type=step_count, help="training steps (default: the hyperparameter file's n_timesteps)")
    tr.add_argument("--seed", type=int)
    tr.add_argument("--tensorboard-log", help="TensorBoard log folder")
    tr.add_argument("--save", help="where to save the trained model (.zip)")
    tr.add_argument("--hyperparams", help="a YAML file or a folder of <algo>.yml (default: benchmarks/hyperparams)")
    tr.add_argument("--eval-episodes", type=count(0), default=100,
                    help="episodes of the final evaluation (0: none), on seed 10000 + --seed, as the benchmarks")  # fmt: skip
    tr.add_argument("--progress-bar", action="store_true")
    add_settings_flag(tr)

    ev = sub.add_parser("eval", help="evaluate a saved model")
    ev.add_argument("path", help="a model saved by `sb3-bonn train --save`")
    _add_env_flags(ev)
    ev.add_argument("--episodes", type=count(1), default=100)
    ev.add_argument("--deterministic", action="store_true")
    ev.add_argument("--seed", type=int)
    ev.add_argument("--json", action="store_true", help="print the result as one JSON line")

    bench = sub.add_parser("benchmark", help="reproduce the paper's experiments").add_subparsers(dest="which", required=True)
    for name, text in (("table1", "Table 1 with its peers and controls"), ("pareto", 'the Pareto front of Figure "compa"')):
        b = bench.add_parser(name, help=text)
        b.add_argument("--workers", type=count(1), help="parallel runs (default: the number of cores)")
        b.add_argument("--timesteps", type=step_count, help="override every run's budget")
        b.add_argument("--tensorboard-log", help="one TensorBoard folder for every run")
        b.add_argument("--out", default=None, help="results folder (default: benchmarks/results)")
    t1 = bench.choices["table1"]
    t1.add_argument("--seeds", type=count(1), default=5)
    t1.add_argument("--rows", nargs="+", metavar="ENV[:EPSILON]", help="rows to run (default: all)")
    t1.add_argument("--quick", action="store_true", help="one seed on a short budget, to check the machinery")
    t1.add_argument("--algos", nargs="+", choices=TABLE1_ALGOS, default=list(TABLE1_ALGOS),
                    help="learned runs of each row (default: all; bonn brings its controls)")  # fmt: skip
    pa = bench.choices["pareto"]
    pa.add_argument("--env", default="Rooms2x2-v0")
    pa.add_argument("--epsilon", type=float, default=0.25)
    pa.add_argument("--lambdas", type=float, nargs="+", default=[0.1, 0.3, 0.5, 1.0, 2.0, 4.0])
    pa.add_argument("--seeds", type=count(1), default=3)
    pa.add_argument("--low-level", nargs="+", default=["position"], help="the x of the non-blind setting")

    zo = sub.add_parser("zoo", add_help=False, help="rl-zoo3's scripts (train, enjoy, record_video, plots) with BONN and R-PG")
    zo.add_argument("script", choices=[*ZOO_SCRIPTS, "install-pth"],
                    help="a zoo script (its flags follow); install-pth: python -m rl_zoo3.train finds bonn, rpg")  # fmt: skip
    zo.add_argument("zoo_args", nargs=argparse.REMAINDER, help="the script's flags, as rl-zoo3 takes them")

    an = sub.add_parser("analyze", help="trajectories, t-SNE of options, the maze: figures and numbers")
    an.add_argument("kind", choices=["trajectories", "tsne", "maze"])
    an.add_argument("path", help="a BONN model saved by `sb3-bonn train --save`")
    an.add_argument("--env", default=None, help="environment id (default: Rooms3x3-v0, or OracleMaze-v0 for maze)")
    an.add_argument("--epsilon", type=float, default=0.0)
    an.add_argument("--episodes", type=count(1), default=200, help="episodes recorded: the numbers are over all of them")
    an.add_argument("--drawn", type=count(1), default=4, help="episodes drawn on the trajectories figure (the maze: 1)")
    an.add_argument("--seed", type=int, default=0)
    an.add_argument("--out", default="analysis", help="folder of the PNG and JSON written")
    return parser


def _check_low_level(model: BaseAlgorithm, low_level: list[int] | list[str] | None) -> None:
    """``eval --low-level`` must name the split the model was trained with, which evaluation reuses."""
    if low_level is None:
        return
    if not isinstance(model, BONN):
        raise ValueError("--low-level is for BONN models: the other algorithms observe everything")
    if low_level != model.low_level:
        raise ValueError(f"the model was trained with low_level={model.low_level}, not {low_level}")


def _benchmark(args: argparse.Namespace) -> None:
    from sb3_bonn.benchmark import RESULTS_DIR, run_pareto, run_table1

    common = dict(workers=args.workers, timesteps=args.timesteps, out=args.out or RESULTS_DIR,
                  tensorboard_log=args.tensorboard_log)  # fmt: skip
    if args.which == "table1":
        report = run_table1(seeds=args.seeds, rows=args.rows, quick=args.quick, algos=args.algos, **common)
        print(report.read_text())
    else:
        make_env_source(args.env, args.epsilon)  # a bad id or epsilon fails here, before any run
        run_pareto(env=args.env, epsilon=args.epsilon, lambdas=args.lambdas, seeds=args.seeds,
                   low_level=args.low_level, **common)  # fmt: skip


def target_overrides(target_obs_rate: float | None, overrides: dict[str, Any]) -> dict[str, Any]:
    """
    ``--set``'s keywords with ``--target-obs-rate``: the multiplier replaces the file's warm-up of
    lambda, which it would otherwise fight (a delay at lambda 0 stays).

    :param target_obs_rate: the rate, or ``None``.
    :param overrides: the ``--set`` keywords.
    """
    if target_obs_rate is None:
        return overrides
    return {"cost_warmup": 0.0, **overrides, "target_obs_rate": target_obs_rate}


def main(argv: Sequence[str] | None = None) -> None:
    """
    Entry point of ``sb3-bonn``.

    :param argv: the arguments (``None``: the command line's).
    """
    args = build_parser().parse_args(argv)
    th.set_num_threads(args.threads)
    try:
        if args.command == "train":
            start = time.perf_counter()
            model = train(
                args.algo,
                args.env,
                timesteps=args.timesteps,
                seed=args.seed,
                acquisition_cost=args.acquisition_cost,
                low_level=parse_low_level(args.low_level),
                epsilon=args.epsilon,
                n_envs=args.n_envs,
                tensorboard_log=args.tensorboard_log,
                hyperparams=args.hyperparams,
                overrides=target_overrides(args.target_obs_rate, dict(args.set)),
                progress_bar=args.progress_bar,
                callback=None if args.progress_bar else ProgressLine(f"{args.algo} {args.env}"),
            )
            print(f"trained {args.algo} on {args.env}: {model.num_timesteps} steps in {time.perf_counter() - start:.1f} s")
            if args.save:
                model.save(args.save)
                print(f"saved to {args.save}")
            if args.eval_episodes > 0:
                env = make_env_source(args.env, args.epsilon)
                result = evaluate(model, env, n_eval_episodes=args.eval_episodes, seed=evaluation_seed(args.seed))
                print(format_result(result))
        elif args.command == "eval":
            model = load_model(args.path)
            _check_low_level(model, parse_low_level(args.low_level))
            env = make_env_source(args.env, args.epsilon)
            result = evaluate(model, env, n_eval_episodes=args.episodes, deterministic=args.deterministic, seed=args.seed)
            print(json.dumps(result) if args.json else format_result(result))
        elif args.command == "benchmark":
            _benchmark(args)
        elif args.command == "zoo":
            if args.script == "install-pth":
                from sb3_bonn.zoo.plugin import install_pth

                print(f"wrote {install_pth()}")
            else:
                from sb3_bonn.zoo.command import run

                run(args.script, args.zoo_args)
        elif args.command == "analyze":
            from sb3_bonn.analysis import analyze

            env = args.env or ("OracleMaze-v0" if args.kind == "maze" else "Rooms3x3-v0")
            numbers = analyze(args.kind, args.path, env, episodes=args.episodes, epsilon=args.epsilon, out=args.out,
                              seed=args.seed, drawn=args.drawn)  # fmt: skip
            print(json.dumps(numbers, indent=2, default=float))
    except (ValueError, TypeError, KeyError, IndexError, FileNotFoundError, RuntimeError, gym.error.Error) as error:
        if args.traceback:
            raise  # a bug, not bad input, is told apart by where it was raised
        print(f"sb3-bonn: error: {error}", file=sys.stderr)
        raise SystemExit(2) from error


if __name__ == "__main__":
    main()
