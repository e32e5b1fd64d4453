"""The ``sb3-bonn`` command line: train and evaluate BONN and R-PG, hyperparameters from YAML."""

from __future__ import annotations

import argparse
import ast
import functools
import inspect
import json
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
import yaml
from gymnasium.envs.registration import load_env_creator
from sb3_contrib import RecurrentPPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_bonn.benchmark import TABLE1_ALGOS
from sb3_bonn.bonn import BONN
from sb3_bonn.common.episodic import EpisodicPolicyGradient, vectorize
from sb3_bonn.common.evaluation import evaluate
from sb3_bonn.common.wrappers import ActionNoiseWrapper
from sb3_bonn.rpg import RPG
from sb3_bonn_envs.noise import check_epsilon

# RecurrentPPO is the peer a user would pick instead: an LSTM policy on the full observation.
ALGOS: dict[str, type[BaseAlgorithm]] = {"bonn": BONN, "rpg": RPG, "recurrent_ppo": RecurrentPPO}
DEFAULT_POLICY = {"bonn": "BonnPolicy", "rpg": "GruPolicy", "recurrent_ppo": "MlpLstmPolicy"}
HYPERPARAMS_DIR = Path(__file__).resolve().parents[1] / "benchmarks" / "hyperparams"
DEFAULT_TIMESTEPS = 1_000_000
SCHEDULED = ("learning_rate", "clip_range")  # the keys rl-zoo3 lets decay with 'lin_<value>'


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


def make_env_source(env_id: str, epsilon: float = 0.0) -> str | Callable[[], gym.Env]:
    """
    The environment of ``env_id`` with the paper's epsilon action noise: through the
    environment's own ``epsilon`` keyword where it has one (the rooms, the maze), otherwise
    through :class:`~sb3_bonn.ActionNoiseWrapper` (CartPole, LunarLander).

    :param env_id: the environment id.
    :param epsilon: the probability of a random action; 0 gives the id itself.
    :return: the id, or a function that makes the noisy environment.
    """
    check_epsilon(epsilon)
    spec = gym.spec(env_id)  # an unknown id fails here, before any work
    if epsilon == 0.0:
        return env_id
    creator = load_env_creator(spec.entry_point) if isinstance(spec.entry_point, str) else spec.entry_point
    if "epsilon" in inspect.signature(creator).parameters:
        return functools.partial(gym.make, env_id, epsilon=epsilon)
    return functools.partial(_noisy, env_id, epsilon)


def _noisy(env_id: str, epsilon: float) -> gym.Env:
    return ActionNoiseWrapper(gym.make(env_id), epsilon)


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
        return name, _policy_kwargs(value)
    try:
        return name, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return name, value


def _literal(node: ast.expr) -> Any:
    """A value of an rl-zoo3 ``policy_kwargs`` string: literals, ``dict(...)`` and ``nn.<Module>`` names."""
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict" and not node.args:
        return {kw.arg: _literal(kw.value) for kw in node.keywords if kw.arg is not None}
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "nn":
        module = getattr(th.nn, node.attr, None)
        if not (isinstance(module, type) and issubclass(module, th.nn.Module)):
            raise ValueError(f"nn.{node.attr} is not a torch.nn module")
        return module
    if isinstance(node, ast.List):
        return [_literal(e) for e in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_literal(e) for e in node.elts)
    return ast.literal_eval(node)


def _policy_kwargs(value: Any) -> dict[str, Any]:
    """rl-zoo3 writes ``policy_kwargs`` as a string ``"dict(...)"``; accept that or a mapping."""
    if isinstance(value, dict):
        return dict(value)
    literal = _literal(ast.parse(str(value), mode="eval").body)
    if not isinstance(literal, dict):
        raise ValueError(f"policy_kwargs must be a dict, got {value!r}")
    return literal


VARIANT_KEYS = ("epsilon", "acquisition_cost", "low_level")  # what a ``variants`` entry's ``when`` may test


def load_hyperparams(
    algo: str,
    env_id: str,
    path: str | Path | None = None,
    epsilon: float = 0.0,
    acquisition_cost: float | None = None,
    low_level: list[int] | list[str] | None = None,
) -> dict[str, Any]:
    """
    The hyperparameters of ``algo`` on ``env_id`` from an rl-zoo3 style YAML file keyed by env id.

    An entry may hold ``variants``: a list of mappings, each with a ``when`` (values of
    ``epsilon``, ``acquisition_cost`` and ``low_level``, all of which must match) and the keywords
    that replace the entry's for that setting, in order (``policy_kwargs`` merged). They hold the
    settings that one row of Table 1 needs and the others do not, such as a warm-up of lambda.

    :param algo: ``"bonn"`` or ``"rpg"``.
    :param env_id: the environment id.
    :param path: a YAML file, or a folder holding ``<algo>.yml`` (default: ``benchmarks/hyperparams``).
    :param epsilon: the action noise of the run, matched against ``when``.
    :param acquisition_cost: lambda of the run (``None``: the entry's own), matched against ``when``.
    :param low_level: what goes to ``x`` in the run (``None``: the entry's own, blind if none),
        matched against ``when``.
    :return: constructor keywords, plus ``n_timesteps`` and ``policy`` when the file sets them;
        empty, with a warning, when there is no file or no entry for the environment.
    :raises ValueError: for a variant without ``when``, testing another key, or testing
        ``low_level`` with something else than a list.
    :raises FileNotFoundError: for a ``path`` that does not exist.
    """
    given = Path(path) if path is not None else HYPERPARAMS_DIR
    if path is not None and not given.exists():
        raise FileNotFoundError(f"no hyperparameter file or folder {given}")
    path = given / f"{algo}.yml" if given.is_dir() else given
    if not path.exists():
        # A folder without this algorithm's file, or a package installed without its source tree.
        message = f"no hyperparameter file {path}: {algo} on {env_id} trains with the constructor's defaults"
        warnings.warn(message, stacklevel=2)
        return {}
    entries = yaml.safe_load(path.read_text()) or {}
    if env_id not in entries:
        warnings.warn(f"{path} has no entry for {env_id}: {algo} trains with the constructor's defaults", stacklevel=2)
    params = dict(entries.get(env_id) or {})
    variants = params.pop("variants", None) or []
    setting = {
        "epsilon": float(epsilon),
        "acquisition_cost": acquisition_cost if acquisition_cost is not None else params.get("acquisition_cost"),
        "low_level": low_level if low_level is not None else params.get("low_level"),
    }
    if "policy_kwargs" in params:
        params["policy_kwargs"] = _policy_kwargs(params["policy_kwargs"])
    for variant in variants:
        variant = dict(variant)
        when = variant.pop("when", None)
        if not isinstance(when, dict) or not set(when) <= set(VARIANT_KEYS):
            raise ValueError(f"{path}: each variant of {env_id} needs a 'when' mapping of {VARIANT_KEYS}, got {when!r}")
        if not isinstance(when.get("low_level"), (list, type(None))):
            # A bare key would never equal the run's list of keys, and the variant would never apply.
            raise ValueError(f"{path}: a variant of {env_id} tests low_level {when['low_level']!r}: write it as a list")
        if all(_same_setting(setting[k], v) for k, v in when.items()):
            if "policy_kwargs" in variant:
                variant["policy_kwargs"] = {**params.get("policy_kwargs", {}), **_policy_kwargs(variant["policy_kwargs"])}
            params.update(variant)
    for key in SCHEDULED:
        if key in params:
            params[key] = parse_schedule(params[key])
    return params


def _same_setting(value: Any, wanted: Any) -> bool:
    """Whether a run's setting is the one a variant asks for (numbers compared as floats)."""
    if isinstance(wanted, (int, float)) and not isinstance(wanted, bool):
        return value is not None and float(value) == float(wanted)
    return value == wanted


class HeldLinearSchedule:
    """
    ``start`` for the first ``hold`` of the training, then a linear decay to zero at its end:
    a learning rate kept while the task is learned and decayed once the cost is at its full value
    (``hold=0`` is rl-zoo3's ``lin_<number>``, a decay over the whole training).

    :param start: the value held.
    :param hold: the fraction of the training it is held for, in ``[0, 1)``.
    """

    def __init__(self, start: float, hold: float) -> None:
        if not 0.0 <= hold < 1.0:
            raise ValueError(f"the fraction a scheduled value is held for must be in [0, 1), got {hold}")
        self.start, self.hold = start, hold

    def __call__(self, progress_remaining: float) -> float:
        return self.start * min(1.0, progress_remaining / (1.0 - self.hold))

    def __repr__(self) -> str:
        return f"HeldLinearSchedule(start={self.start}, hold={self.hold})"


def parse_schedule(rate: float | str) -> float | HeldLinearSchedule:
    """
    A number; rl-zoo3's ``lin_<number>``, a value that decays linearly to zero over the training;
    or ``lin_<number>_from_<fraction>``, held for the first ``fraction`` of the training and then
    decayed linearly to zero (:class:`HeldLinearSchedule`).

    :param rate: a number, ``lin_<number>`` or ``lin_<number>_from_<fraction>``.
    """
    if not isinstance(rate, str):
        return rate
    wrong = f"a scheduled value must be a number, 'lin_<number>' or 'lin_<number>_from_<fraction>', got {rate!r}"
    if not rate.startswith("lin_"):
        raise ValueError(wrong)
    value, sep, hold = rate.removeprefix("lin_").partition("_from_")
    try:
        start, held = float(value), float(hold) if sep else 0.0
    except ValueError:
        raise ValueError(wrong) from None
    return HeldLinearSchedule(start, held)


def build(
    algo: str,
    env_id: str,
    timesteps: int | None = None,
    seed: int | None = None,
    acquisition_cost: float | None = None,
    low_level: list[int] | list[str] | None = None,
    epsilon: float = 0.0,
    n_envs: int | None = None,
    tensorboard_log: str | None = None,
    hyperparams: str | Path | None = None,
    overrides: dict[str, Any] | None = None,
) -> tuple[BaseAlgorithm, int]:
    """
    Build a model from the YAML hyperparameters and the given overrides, untrained: every
    argument is checked here, before any training.

    :param algo: ``"bonn"``, ``"rpg"`` or ``"recurrent_ppo"``.
    :param env_id: the environment id.
    :param timesteps: training steps (default: the file's ``n_timesteps``).
    :param seed: the seed.
    :param acquisition_cost: lambda (BONN only).
    :param low_level: what goes to ``x`` (BONN only).
    :param epsilon: the action noise (see :func:`make_env_source`).
    :param n_envs: parallel environments.
    :param tensorboard_log: TensorBoard folder.
    :param hyperparams: a YAML file or folder (see :func:`load_hyperparams`).
    :param overrides: further constructor keywords, applied last (``policy_kwargs`` are merged
        into the file's).
    :return: the model and its training steps.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}: choose from {sorted(ALGOS)}")
    setting = {"epsilon": epsilon, "acquisition_cost": acquisition_cost, "low_level": low_level}
    params = load_hyperparams(algo, env_id, hyperparams, **setting)
    n_timesteps = int(timesteps if timesteps is not None else params.pop("n_timesteps", DEFAULT_TIMESTEPS))
    params.pop("n_timesteps", None)
    policy = params.pop("policy", DEFAULT_POLICY[algo])
    flags = {"n_envs": n_envs, "seed": seed, "tensorboard_log": tensorboard_log}
    if algo == "bonn":
        flags.update(acquisition_cost=acquisition_cost, low_level=low_level)
    elif acquisition_cost is not None or low_level is not None:
        raise ValueError("--acquisition-cost and --low-level are for BONN: the other algorithms observe everything")
    params.update({k: v for k, v in flags.items() if v is not None})
    overrides = {k: parse_schedule(v) if k in SCHEDULED else v for k, v in (overrides or {}).items()}
    if "policy_kwargs" in overrides:
        overrides["policy_kwargs"] = {**params.get("policy_kwargs", {}), **overrides["policy_kwargs"]}
    params.update(overrides)
    if n_timesteps < 1:
        raise ValueError(f"timesteps must be >= 1, got {n_timesteps}")
    source = make_env_source(env_id, epsilon)
    cls = ALGOS[algo]
    if issubclass(cls, EpisodicPolicyGradient):
        return cls(policy, source, **params), n_timesteps
    return cls(policy, vectorize(source, n_envs=params.pop("n_envs", 1), seed=seed), **params), n_timesteps


def train(
    *args: Any,
    progress_bar: bool = False,
    callback: MaybeCallback = None,
    tb_log_name: str | None = None,
    **kwargs: Any,
) -> BaseAlgorithm:
    """
    Build a model with :func:`build` (``args`` and ``kwargs`` are its arguments) and train it
    for the steps that :func:`build` returns.

    :param progress_bar: show a progress bar.
    :param callback: SB3 callback(s) for ``learn``.
    :param tb_log_name: the TensorBoard run's name (default: the algorithm's class name).
    :return: the trained model.
    """
    model, n_timesteps = build(*args, **kwargs)
    name = {"tb_log_name": tb_log_name} if tb_log_name is not None else {}
    return model.learn(n_timesteps, callback=callback, progress_bar=progress_bar, **name)


def load_model(path: str | Path) -> BaseAlgorithm:
    """
    Load a saved BONN, RPG or RecurrentPPO, whichever the file holds.

    :param path: a model saved by ``save``.
    """
    data, _, _ = load_from_zip_file(path, load_data=True)
    assert data is not None
    policy_class = data["policy_class"]
    for cls in ALGOS.values():
        if any(policy_class is alias for alias in cls.policy_aliases.values()):
            return cls.load(path)
    raise ValueError(f"{path} holds a {policy_class.__name__}, which is not a policy of {sorted(ALGOS)}")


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
    _add_env_flags(tr)
    tr.add_argument("--n-envs", type=count(1))
    tr.add_argument("--timesteps", type=step_count, help="training steps (default: the hyperparameter file's n_timesteps)")
    tr.add_argument("--seed", type=int)
    tr.add_argument("--tensorboard-log", help="TensorBoard log folder")
    tr.add_argument("--save", help="where to save the trained model (.zip)")
    tr.add_argument("--hyperparams", help="a YAML file or a folder of <algo>.yml (default: benchmarks/hyperparams)")
    tr.add_argument("--eval-episodes", type=count(0), default=100, help="episodes of the final evaluation (0: none)")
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
                overrides=dict(args.set),
                progress_bar=args.progress_bar,
            )
            print(f"trained {args.algo} on {args.env}: {model.num_timesteps} steps in {time.perf_counter() - start:.1f} s")
            if args.save:
                model.save(args.save)
                print(f"saved to {args.save}")
            if args.eval_episodes > 0:
                env = make_env_source(args.env, args.epsilon)
                print(format_result(evaluate(model, env, n_eval_episodes=args.eval_episodes, seed=args.seed)))
        elif args.command == "eval":
            model = load_model(args.path)
            _check_low_level(model, parse_low_level(args.low_level))
            env = make_env_source(args.env, args.epsilon)
            result = evaluate(model, env, n_eval_episodes=args.episodes, deterministic=args.deterministic, seed=args.seed)
            print(json.dumps(result) if args.json else format_result(result))
        elif args.command == "benchmark":
            _benchmark(args)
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
