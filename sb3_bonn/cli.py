"""The ``sb3-bonn`` command line: train and evaluate BONN and R-PG, hyperparameters from YAML."""

from __future__ import annotations

import argparse
import ast
import json
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_bonn.benchmarks.pareto import DEFAULT_LAMBDAS
from sb3_bonn.benchmarks.runs import RESULTS_DIR, group, read_results
from sb3_bonn.benchmarks.table1 import PAPER_TABLE1, TABLE1_ALGOS
from sb3_bonn.bonn import BONN
from sb3_bonn.common.callbacks import ProgressLine
from sb3_bonn.common.evaluation import evaluate, evaluation_seed
from sb3_bonn.common.lagrangian import check_rate
from sb3_bonn.zoo import ALGOS, build, load_model, make_env_source, parse_policy_kwargs, target_overrides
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


def rate(text: str) -> float:
    """
    An argparse type: a target acquisition rate, a fraction of the steps in (0, 1].

    :param text: the flag's text.
    """
    try:
        return check_rate(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"a target rate is a fraction of the steps, in (0, 1]; got {text!r}") from None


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
    return name, _literal(value)


def _literal(value: str) -> Any:
    """A Python literal, or else the text itself."""
    try:
        return ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return value


def parse_env_kwarg(text: str) -> tuple[str, Any]:
    """
    An ``--env-kwargs NAME:VALUE`` item, as rl-zoo3 writes them: a keyword of the environment and
    its value, a Python literal or else the text itself (``lazy:True``, ``k:4``).

    :param text: the flag's ``NAME:VALUE`` text.
    """
    name, sep, value = text.partition(":")
    if not sep or not name.isidentifier():
        raise argparse.ArgumentTypeError(f"an environment keyword is NAME:VALUE with NAME a keyword, got {text!r}")
    if name == "epsilon":
        raise argparse.ArgumentTypeError("epsilon is not an --env-kwargs keyword: use --epsilon")
    return name, _literal(value)


def format_result(result: dict[str, float]) -> str:
    """
    A readable table of an evaluation.

    :param result: the numbers of :func:`~sb3_bonn.evaluate`.
    """
    width = max(len(k) for k in result)
    return "\n".join(f"{k:<{width}}  {v:10.3f}" for k, v in result.items())


def _add_env_flags(parser: argparse.ArgumentParser, trained: bool = False) -> None:
    same = " (must be the training's)" if trained else ""
    parser.add_argument("--env", required=True, help="a gymnasium environment id, e.g. CartPole-v0 or Rooms3x3-v0")
    parser.add_argument("--low-level", nargs="+", metavar="KEY_OR_INDEX",
                        help=f"observation keys or indices that BONN sees at every step, as x{same} (default: none, the "
                             "paper's blind setting)")  # fmt: skip
    parser.add_argument("--epsilon", type=float, default=0.0,
                        help=f"probability that an action is replaced by a random one{same} (default: 0)")  # fmt: skip
    parser.add_argument("--env-kwargs", nargs="+", type=parse_env_kwarg, default=[], metavar="NAME:VALUE",
                        help=f"keywords of the environment{same}, e.g. lazy:True (the lazy maze; default: none)")  # fmt: skip


def add_script_sweep_flags(parser: argparse.ArgumentParser, seeds: int, out: str) -> None:
    """
    The flags of a benchmark script's sweep (``benchmarks/cartpole.py``, ``benchmarks/continuous.py``):
    ``--seeds``, ``--workers``, ``--address``, ``--timesteps`` and ``--out``.

    :param parser: the script's parser.
    :param seeds: the default number of seeds.
    :param out: the default prefix of the results written.
    """
    parser.add_argument("--seeds", type=count(1), default=seeds)
    parser.add_argument("--workers", type=count(1), default=2, help="CPUs of the local Ray")
    parser.add_argument("--address", help="a running Ray cluster's HOST:PORT (default: RAY_ADDRESS, else a local Ray)")
    parser.add_argument("--timesteps", type=step_count, help="override the hyperparameter files' n_timesteps")
    parser.add_argument("--out", default=out, help="prefix of the .csv and .md written")


def add_settings_flag(parser: argparse.ArgumentParser) -> None:
    """
    The ``--set NAME=VALUE ...`` flag (:func:`parse_setting`), of ``train`` and of the tuning script.

    :param parser: the parser to add it to.
    """
    parser.add_argument("--set", nargs="+", action="extend", type=parse_setting, default=[], metavar="NAME=VALUE",
                        help="constructor keywords over the file's, e.g. gamma=0.9 learning_rate=lin_0.01 "
                             "'policy_kwargs=dict(n_gru=16)' (merged into the file's policy_kwargs; a repeated --set adds "
                             "to the earlier; default: none)")  # fmt: skip


DESCRIPTION = (
    "Train, evaluate and analyse BONN, the Budgeted Option Neural Network (Leon and Denoyer, arXiv 1611.06824), "
    "and its full-observation baseline R-PG. Hyperparameters come from benchmarks/hyperparams/<algo>.yml."
)
TRAIN_EXAMPLES = """examples:

  sb3-bonn train --algo bonn --env CartPole-v0 --acquisition-cost 0.5 --timesteps 20000 --seed 0 --save bonn.zip
  sb3-bonn train --algo bonn --env CartPole-v0 --acquisition-cost 0.5 --seed 0   # the file's 8 M steps
  sb3-bonn train --algo bonn --env Rooms2x2-v0 --low-level position --seed 0 --save rooms.zip
  sb3-bonn train --algo rpg --env CartPole-v0 --set gamma=0.9 learning_rate=lin_0.01"""
EVAL_EXAMPLES = """examples:

  sb3-bonn eval bonn.zip --env CartPole-v0
  sb3-bonn eval rooms.zip --env Rooms2x2-v0 --low-level position --episodes 200 --json"""
PARETO_EXAMPLES = """examples:

  sb3-bonn benchmark pareto --env Rooms2x2-v0 --epsilon 0.25 --lambdas 0.5 1 2 --seeds 5 --workers 2
  sb3-bonn benchmark pareto --env CartPole-v0 --epsilon 0 --low-level 0 2 --targets 0.03 0.05 0.1   # over rates
  sb3-bonn benchmark pareto --timesteps 20000 --seeds 1 --out /tmp/pareto   # checks the machinery"""
ANALYZE_EXAMPLES = """examples:

  sb3-bonn analyze trajectories rooms.zip --env Rooms2x2-v0   # acquisition points on the rooms map
  sb3-bonn analyze tsne rooms.zip --env Rooms2x2-v0           # option vectors by the goal's direction
  sb3-bonn analyze maze maze.zip                              # instruction requests in the oracle maze"""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Epilogs keep their lines (the examples); the flags' help wraps as usual."""


def table1_epilog(results: str | Path = RESULTS_DIR / "table1.csv") -> str:
    """
    ``benchmark table1 --help``'s list of rows, each with its runs per seed and what one seed of
    them cost, summed from the wall of each run in the results file.

    :param results: the results file whose walls are summed.
    """
    results_rows = read_results(results)
    lines = ["rows (--rows ENV or ENV:EPSILON): a seed of a row is R-PG, RecurrentPPO, and for each lambda BONN with",
             "its coin and fixed-period controls; its cost is the mean wall of each kind of run in",
             "benchmarks/results/table1.csv, summed (one core a run):", ""]  # fmt: skip
    for env, eps in dict.fromkeys((env, eps) for env, eps, _, _ in PAPER_TABLE1):
        lambdas = [f"{cost:g}" for e, p, algo, cost in PAPER_TABLE1 if (e, p) == (env, eps) and algo == "bonn"]
        kinds = 2 + 3 * len(lambdas)  # R-PG, RecurrentPPO, and each lambda's BONN with its two controls
        cells = group((r for r in results_rows if (r["env"], float(r["epsilon"])) == (env, eps)), "algo", "lambda")
        hours = sum(statistics.fmean(float(r["wall_s"]) for r in rs) for rs in cells.values()) / 3600
        measured = f"{hours:.1f} core-hours" + ("" if len(cells) == kinds else f" for the {len(cells)} measured")
        lines.append(f"  {f'{env}:{eps:g}':<20}lambda {', '.join(lambdas)}: {kinds} runs a seed, {measured}")
    return "\n".join([*lines, "", "examples:", "",
                       "  sb3-bonn benchmark table1 --rows CartPole-v0:0 --quick   # one seed, 50,000 steps",
                       "  sb3-bonn benchmark table1 --rows CartPole-v0 --seeds 5 --workers 2",
                       "  sb3-bonn benchmark table1 --rows Rooms3x3-v0:0.25 --algos rpg   # R-PG only"])  # fmt: skip


ZOO_EXAMPLES = """examples:
  sb3-bonn zoo train --algo bonn --env CartPole-v0 --seed 0 -f logs
  sb3-bonn zoo enjoy --algo bonn --env CartPole-v0 -f logs --no-render
  sb3-bonn zoo train --algo bonn --env CartPole-v0 -optimize --storage logs/bonn.log --study-name bonn
  sb3-bonn zoo train -h      the zoo's own flags
"""


def build_parser() -> argparse.ArgumentParser:
    """The ``sb3-bonn`` parser: every flag with its help and default, examples in each command's epilog."""
    parser = argparse.ArgumentParser(prog="sb3-bonn", description=DESCRIPTION, formatter_class=HelpFormatter,
                                     epilog="run 'sb3-bonn COMMAND --help' for a command's flags and examples")  # fmt: skip
    parser.add_argument(
        "--threads", type=count(1), default=1, help="torch threads (default: 1, the fastest for these networks)"
    )
    parser.add_argument("--traceback", action="store_true", help="on an error, the full traceback rather than one line")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    tr = sub.add_parser("train", help="train BONN, R-PG or RecurrentPPO", description="Train a model with the "
                        "hyperparameter file's settings for the environment and setting, then evaluate it.",
                        epilog=TRAIN_EXAMPLES, formatter_class=HelpFormatter)  # fmt: skip
    tr.add_argument("--algo", choices=sorted(ALGOS), required=True,
                    help="bonn: budgeted options; rpg: the paper's R-PG, full observation; recurrent_ppo: sb3-contrib's, "
                         "a peer on the full observation; ppo: SB3's, the feed-forward peer")  # fmt: skip
    tr.add_argument("--acquisition-cost", type=float, metavar="LAMBDA",
                    help="lambda, the cost of acquiring y, BONN only (default: the file's, else 0.5)")  # fmt: skip
    tr.add_argument("--target-obs-rate", type=float, metavar="RATE",
                    help="BONN: keep acquisitions / steps at this rate, lambda moved by a Lagrange multiplier from 0; "
                         "replaces the file's warm-up of lambda; not in the paper (default: none)")  # fmt: skip
    _add_env_flags(tr)
    tr.add_argument("--n-envs", type=count(1), help="parallel environments (default: the file's, else 1)")
    tr.add_argument("--timesteps", type=step_count,
                    help="a minimum: training ends with the first whole batch of episodes past it, so a little more "
                         "runs (default: the file's n_timesteps for the setting, printed before training)")  # fmt: skip
    tr.add_argument("--seed", type=int, help="training seed; the evaluation runs on 10000 + it (default: none)")
    tr.add_argument("--tensorboard-log", metavar="DIR", help="TensorBoard log folder (default: none)")
    tr.add_argument("--save", metavar="PATH", help="where to save the trained model, a .zip (default: not saved)")
    tr.add_argument("--hyperparams", metavar="FILE_OR_DIR",
                    help="a YAML file, or a folder of <algo>.yml (default: benchmarks/hyperparams)")  # fmt: skip
    tr.add_argument("--eval-episodes", type=count(0), default=100,
                    help="episodes of the final evaluation, on seed 10000 + --seed as the benchmarks "
                         "(default: 100; 0: none)")  # fmt: skip
    tr.add_argument("--progress-bar", action="store_true", help="show a progress bar of the training steps")
    add_settings_flag(tr)

    ev = sub.add_parser("eval", help="evaluate a saved model", formatter_class=HelpFormatter, epilog=EVAL_EXAMPLES,
                        description="Evaluate a saved model: the task reward (without the cost) and the share of steps "
                                    "observed. Seeded, so the same model and flags print the same numbers.")  # fmt: skip
    ev.add_argument("path", help="a model saved by `sb3-bonn train --save`")
    _add_env_flags(ev, trained=True)
    ev.add_argument("--episodes", type=count(1), default=100, help="evaluation episodes (default: 100)")
    ev.add_argument("--deterministic", action="store_true", help="take the most likely choices (default: sample them)")
    ev.add_argument("--seed", type=int, default=0, help="evaluation seed (default: 0)")
    ev.add_argument("--json", action="store_true", help="print the result as one JSON line")

    bench = sub.add_parser("benchmark", help="reproduce the paper's experiments",
                           description="Reproduce the paper's experiments as resumable sweeps of independent runs, "
                           "each a Ray Tune trial.",
                           epilog="run 'sb3-bonn benchmark table1 --help' for the rows and their cost")  # fmt: skip
    which = bench.add_subparsers(dest="which", required=True, metavar="EXPERIMENT")
    pages = {"table1": ("Table 1 with its peers and controls", table1_epilog()),
             "pareto": ('the Pareto front of Figure "compa"', PARETO_EXAMPLES)}  # fmt: skip
    for name, (text, epilog) in pages.items():
        b = which.add_parser(name, help=text, description=text[0].upper() + text[1:] + ". A sweep started again skips "
                             "the runs written to its CSV.", epilog=epilog, formatter_class=HelpFormatter)  # fmt: skip
        b.add_argument("--workers", type=count(1),
                       help="CPUs of the local Ray, one run each (default: the number of cores)")  # fmt: skip
        b.add_argument("--address", metavar="HOST:PORT",
                       help="a running Ray cluster to send the runs to (default: RAY_ADDRESS, else a local Ray)")  # fmt: skip
        b.add_argument("--timesteps", type=step_count, help="every run's budget, a minimum (default: the files')")
        b.add_argument("--tensorboard-log", metavar="DIR", help="TensorBoard folder, one subfolder a run (default: none)")
        b.add_argument("--out", default=None, metavar="DIR", help="results folder (default: benchmarks/results)")
    t1 = which.choices["table1"]
    t1.add_argument("--seeds", type=count(1), default=5, help="seeds 0 .. N-1 of every run (default: 5)")
    t1.add_argument("--rows", nargs="+", metavar="ENV[:EPSILON]", help="rows to run, listed below (default: all)")
    t1.add_argument("--quick", action="store_true", help="one seed on 50,000 steps, to check the machinery")
    t1.add_argument("--algos", nargs="+", choices=TABLE1_ALGOS, default=list(TABLE1_ALGOS),
                    help="learned runs of each row; bonn brings its controls (default: all)")  # fmt: skip
    pa = which.choices["pareto"]
    pa.add_argument("--env", default="Rooms2x2-v0", help="environment id (default: Rooms2x2-v0)")
    pa.add_argument("--epsilon", type=float, default=0.25, help="action noise (default: 0.25, the paper's Section 5.3)")
    swept = pa.add_mutually_exclusive_group()
    swept.add_argument("--lambdas", type=float, nargs="+", metavar="LAMBDA",
                       help="acquisition costs, one point of each front a lambda (default: "
                            f"{' '.join(f'{c:g}' for c in DEFAULT_LAMBDAS)})")  # fmt: skip
    swept.add_argument("--targets", type=rate, nargs="+", metavar="RATE",
                       help="target acquisition rates in (0, 1] instead of lambdas, one point a rate: BONN's "
                            "--target-obs-rate, lambda moved from the file's; the report says whether each point's obs "
                            "is within 0.01 of its rate (not in the paper; default: none)")  # fmt: skip
    pa.add_argument("--seeds", type=count(1), default=3, help="seeds 0 .. N-1 of every point (default: 3)")
    pa.add_argument("--low-level", nargs="+", default=["position"], metavar="KEY_OR_INDEX",
                    help="the x of the setting set against blind, keys or indices (default: position)")  # fmt: skip

    zo = sub.add_parser("zoo", add_help=False, help="rl-zoo3's scripts (train, enjoy, record_video, plots) with BONN and R-PG",
                        description="rl-zoo3's scripts, bonn and rpg registered; the flags after the script are the zoo's.",
                        epilog=ZOO_EXAMPLES, formatter_class=HelpFormatter)  # fmt: skip
    zo.add_argument("script", choices=[*ZOO_SCRIPTS, "install-pth"],
                    help="a zoo script (its flags follow); install-pth: python -m rl_zoo3.train finds bonn, rpg")  # fmt: skip
    zo.add_argument("zoo_args", nargs=argparse.REMAINDER, help="the script's flags, as rl-zoo3 takes them")

    an = sub.add_parser("analyze", help="trajectories, t-SNE of options, the maze: figures and numbers",
                        description="Record episodes of a saved BONN model and write a PNG and a JSON of their numbers.",
                        epilog=ANALYZE_EXAMPLES, formatter_class=HelpFormatter)  # fmt: skip
    an.add_argument("kind", choices=["trajectories", "tsne", "maze"], help="what to draw")
    an.add_argument("path", help="a BONN model saved by `sb3-bonn train --save`")
    an.add_argument("--env", default=None, help="environment id (default: Rooms3x3-v0, or OracleMaze-v0 for maze)")
    an.add_argument("--epsilon", type=float, default=0.0, help="action noise (default: 0)")
    an.add_argument(
        "--episodes", type=count(1), default=200, help="episodes recorded: the numbers are over all of them (default: 200)"
    )
    an.add_argument(
        "--drawn", type=count(1), default=4, help="episodes drawn on the trajectories figure (default: 4; the maze: 1)"
    )
    an.add_argument("--seed", type=int, default=0, help="seed of the recorded episodes (default: 0)")
    an.add_argument("--out", default="analysis", metavar="DIR", help="folder of the PNG and JSON written (default: analysis)")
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
    from sb3_bonn.benchmarks.pareto import run_pareto
    from sb3_bonn.benchmarks.runs import RESULTS_DIR
    from sb3_bonn.benchmarks.table1 import run_table1

    common = dict(workers=args.workers, timesteps=args.timesteps, out=args.out or RESULTS_DIR,
                  tensorboard_log=args.tensorboard_log, address=args.address)  # fmt: skip
    if args.which == "table1":
        report = run_table1(seeds=args.seeds, rows=args.rows, quick=args.quick, algos=args.algos, **common)
        print(report.read_text())
    else:
        make_env_source(args.env, args.epsilon)  # a bad id or epsilon fails here, before any run
        run_pareto(env=args.env, epsilon=args.epsilon, lambdas=args.lambdas, targets=args.targets, seeds=args.seeds,
                   low_level=parse_low_level(args.low_level), **common)  # fmt: skip


def main(argv: Sequence[str] | None = None) -> None:
    """
    Entry point of ``sb3-bonn``.

    :param argv: the arguments (``None``: the command line's).
    """
    # The paper's CartPole is v0, which gymnasium marks out of date at every make, in raw colour
    # codes: the user can do nothing about it, so it is silenced here, once for every command.
    warnings.filterwarnings("ignore", message=r".*CartPole-v0 is out of date", category=DeprecationWarning)
    args = build_parser().parse_args(argv)
    th.set_num_threads(args.threads)
    try:
        if args.command == "train":
            start = time.perf_counter()
            model, n_timesteps = build(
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
                env_kwargs=dict(args.env_kwargs),
            )
            budget = "--timesteps" if args.timesteps is not None else "the hyperparameter file's n_timesteps"
            print(
                f"training {args.algo} on {args.env} for at least {n_timesteps:,} steps ({budget}; whole batches of episodes)"
            )
            progress = None if args.progress_bar else ProgressLine(f"{args.algo} {args.env}")
            model.learn(n_timesteps, callback=progress, progress_bar=args.progress_bar)
            print(f"trained {args.algo} on {args.env}: {model.num_timesteps} steps in {time.perf_counter() - start:.1f} s")
            if args.save:
                model.save(args.save)
                print(f"saved to {args.save}")
            if args.eval_episodes > 0:
                env = make_env_source(args.env, args.epsilon, dict(args.env_kwargs))
                result = evaluate(model, env, n_eval_episodes=args.eval_episodes, seed=evaluation_seed(args.seed))
                print(format_result(result))
        elif args.command == "eval":
            model = load_model(args.path)
            _check_low_level(model, parse_low_level(args.low_level))
            env = make_env_source(args.env, args.epsilon, dict(args.env_kwargs))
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
    except (ValueError, TypeError, KeyError, IndexError, OSError, RuntimeError, gym.error.Error) as error:
        if args.traceback:
            raise  # a bug, not bad input, is told apart by where it was raised
        print(f"sb3-bonn: error: {error}", file=sys.stderr)
        raise SystemExit(2) from error


if __name__ == "__main__":
    main()
