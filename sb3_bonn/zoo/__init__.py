"""
Models from the hyperparameter files: ``benchmarks/hyperparams/<algo>.yml`` laid out as rl-zoo3's,
read, resolved for a setting, merged with a run's own keywords and built into an untrained or
trained model. The command line and the benchmarks build their models here; :mod:`sb3_bonn.zoo.plugin`
hands the same files to rl-zoo3 (which this package does not import, so that ``sb3-bonn train``
runs without it).
"""

from __future__ import annotations

import ast
import inspect
import warnings
from pathlib import Path
from typing import Any

import torch as th
import yaml
from sb3_contrib import RecurrentPPO
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.save_util import load_from_zip_file
from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_bonn.bonn import BONN
from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.common.vec_env import EnvMaker, vectorize
from sb3_bonn.rpg import RPG

# RecurrentPPO is the peer a user would pick instead: an LSTM policy on the full observation;
# PPO, the feed-forward one, is the peer of the continuous-action benchmark.
ALGOS: dict[str, type[BaseAlgorithm]] = {"bonn": BONN, "rpg": RPG, "recurrent_ppo": RecurrentPPO, "ppo": PPO}
DEFAULT_POLICY = {"bonn": "BonnPolicy", "rpg": "GruPolicy", "recurrent_ppo": "MlpLstmPolicy", "ppo": "MlpPolicy"}
HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "benchmarks" / "hyperparams"
DEFAULT_TIMESTEPS = 1_000_000
SCHEDULED = ("learning_rate", "clip_range")  # the keys rl-zoo3 lets decay with 'lin_<value>'


def make_env_source(env_id: str, epsilon: float = 0.0, env_kwargs: dict[str, Any] | None = None) -> EnvMaker:
    """
    The environment of ``env_id`` with the paper's epsilon action noise (see
    :class:`~sb3_bonn.common.vec_env.EnvMaker`), batched where it can be.

    :param env_id: the environment id, or ``module:id`` as ``gymnasium.make`` takes it.
    :param epsilon: the probability of a random action.
    :param env_kwargs: further keywords of the environment (``{"lazy": True}`` for the lazy maze).
    """
    return EnvMaker(env_id, epsilon, env_kwargs)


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


def parse_policy_kwargs(value: Any) -> dict[str, Any]:
    """
    ``policy_kwargs`` as a dict: rl-zoo3 writes them as a string ``"dict(...)"``; accept that or a mapping.

    :param value: the string or the mapping.
    """
    if isinstance(value, dict):
        return dict(value)
    literal = _literal(ast.parse(str(value), mode="eval").body)
    if not isinstance(literal, dict):
        raise ValueError(f"policy_kwargs must be a dict, got {value!r}")
    return literal


VARIANT_KEYS = ("epsilon", "acquisition_cost", "low_level")  # what a ``variants`` entry's ``when`` may test


def read_entry(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """
    The entry of ``env_id`` in the hyperparameter file of ``algo``, as the file writes it.

    :param algo: ``"bonn"``, ``"rpg"``, ``"recurrent_ppo"`` or ``"ppo"``.
    :param env_id: the environment id.
    :param path: a YAML file, or a folder holding ``<algo>.yml`` (default: ``benchmarks/hyperparams``).
    :return: the entry; empty, with a warning, when there is no file or no entry for the environment.
    :raises FileNotFoundError: for a ``path`` that does not exist.
    """
    given = Path(path) if path is not None else HYPERPARAMS_DIR
    if path is not None and not given.exists():
        raise FileNotFoundError(f"no hyperparameter file or folder {given}")
    path = given / f"{algo}.yml" if given.is_dir() else given
    if not path.exists():
        # A folder without this algorithm's file, or a package installed without its source tree.
        message = f"no hyperparameter file {path}: {algo} on {env_id} trains with the constructor's defaults"
        warnings.warn(message, stacklevel=3)
        return {}
    entries = yaml.safe_load(path.read_text()) or {}
    if env_id not in entries:
        warnings.warn(f"{path} has no entry for {env_id}: {algo} trains with the constructor's defaults", stacklevel=3)
    return dict(entries.get(env_id) or {})


def apply_variants(
    entry: dict[str, Any],
    epsilon: float = 0.0,
    acquisition_cost: float | None = None,
    low_level: list[int] | list[str] | None = None,
    where: str = "the entry",
) -> dict[str, Any]:
    """
    An entry resolved for one setting: its ``variants`` (each a ``when``, values of
    ``epsilon``, ``acquisition_cost`` and ``low_level`` that must all match, and the keywords that
    replace the entry's for that setting, in order) applied and dropped, ``policy_kwargs`` parsed
    into a dict and merged key by key. They hold the settings that one row of Table 1 needs and
    the others do not, such as a warm-up of lambda. Schedules stay as the file writes them.

    :param entry: the entry, as :func:`read_entry` gives it.
    :param epsilon: the action noise of the run, matched against ``when``.
    :param acquisition_cost: lambda of the run (``None``: the entry's own), matched against ``when``.
    :param low_level: what goes to ``x`` in the run (``None``: the entry's own, blind if none),
        matched against ``when``.
    :param where: the file and entry, for the error messages.
    :raises ValueError: for a variant without ``when``, testing another key, or testing
        ``low_level`` with something else than a list.
    """
    params = dict(entry)
    variants = params.pop("variants", None) or []
    setting = {
        "epsilon": float(epsilon),
        "acquisition_cost": acquisition_cost if acquisition_cost is not None else params.get("acquisition_cost"),
        "low_level": low_level if low_level is not None else params.get("low_level"),
    }
    if "policy_kwargs" in params:
        params["policy_kwargs"] = parse_policy_kwargs(params["policy_kwargs"])
    for variant in variants:
        variant = dict(variant)
        when = variant.pop("when", None)
        if not isinstance(when, dict) or not set(when) <= set(VARIANT_KEYS):
            raise ValueError(f"{where}: each variant needs a 'when' mapping of {VARIANT_KEYS}, got {when!r}")
        if not isinstance(when.get("low_level"), (list, type(None))):
            # A bare key would never equal the run's list of keys, and the variant would never apply.
            raise ValueError(f"{where}: a variant tests low_level {when['low_level']!r}: write it as a list")
        if all(_same_setting(setting[k], v) for k, v in when.items()):
            if "policy_kwargs" in variant:
                variant["policy_kwargs"] = {**params.get("policy_kwargs", {}), **parse_policy_kwargs(variant["policy_kwargs"])}
            params.update(variant)
    return params


def load_hyperparams(
    algo: str,
    env_id: str,
    path: str | Path | None = None,
    epsilon: float = 0.0,
    acquisition_cost: float | None = None,
    low_level: list[int] | list[str] | None = None,
) -> dict[str, Any]:
    """
    The hyperparameters of ``algo`` on ``env_id`` from an rl-zoo3 style YAML file keyed by env id,
    resolved for the setting (:func:`apply_variants`), schedules parsed (:func:`parse_schedule`).

    :param algo: ``"bonn"`` or ``"rpg"``.
    :param env_id: the environment id.
    :param path: a YAML file, or a folder holding ``<algo>.yml`` (default: ``benchmarks/hyperparams``).
    :param epsilon: the action noise of the run, matched against the variants' ``when``.
    :param acquisition_cost: lambda of the run (``None``: the entry's own).
    :param low_level: what goes to ``x`` in the run (``None``: the entry's own, blind if none).
    :return: constructor keywords, plus ``n_timesteps`` and ``policy`` when the file sets them;
        empty, with a warning, when there is no file or no entry for the environment.
    :raises ValueError: for a malformed variant (see :func:`apply_variants`).
    :raises FileNotFoundError: for a ``path`` that does not exist.
    """
    where = f"the {env_id} entry of {path or HYPERPARAMS_DIR}"
    params = apply_variants(read_entry(algo, env_id, path), epsilon, acquisition_cost, low_level, where)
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


def _keywords(cls: type) -> set[str]:
    """The keywords ``cls`` takes, following ``**kwargs`` up to the base classes it passes them to."""
    names: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        parameters = inspect.signature(klass.__init__).parameters.values()  # type: ignore[misc]
        names |= {p.name for p in parameters if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in parameters):
            break
    return names


def _check_keywords(cls: type[BaseAlgorithm], policy: str | type, params: dict[str, Any]) -> None:
    """A keyword the algorithm does not take fails here, saying so (and where it belongs if the policy takes it)."""
    policy_class = cls.policy_aliases.get(policy, policy) if isinstance(policy, str) else policy
    unknown = sorted(set(params) - _keywords(cls) - {"n_envs"})  # n_envs: build vectorises the peers itself
    if not unknown:
        return
    name, hint = unknown[0], ""
    if isinstance(policy_class, type) and name in _keywords(policy_class):
        hint = f': it is {policy_class.__name__}\'s, so pass it in policy_kwargs (--set "policy_kwargs=dict({name}=...)")'
    raise ValueError(f"{cls.__name__} takes no keyword {name!r}{hint}")


def target_overrides(target_obs_rate: float | None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """
    The constructor keywords ``overrides`` with a target acquisition rate (BONN's
    ``target_obs_rate``; ``sb3-bonn train --target-obs-rate``, a sweep's
    :attr:`~sb3_bonn.benchmarks.runs.RunSpec.target_obs_rate`): the multiplier replaces the file's
    warm-up of lambda, which it would otherwise fight (a delay at lambda 0 stays).

    :param target_obs_rate: the rate, or ``None``.
    :param overrides: further keywords (``--set``'s).
    """
    overrides = dict(overrides or {})
    if target_obs_rate is None:
        return overrides
    return {"cost_warmup": 0.0, **overrides, "target_obs_rate": target_obs_rate}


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
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[BaseAlgorithm, int]:
    """
    Build a model from the YAML hyperparameters and the given overrides, untrained: every
    argument is checked here, before any training.

    :param algo: ``"bonn"``, ``"rpg"``, ``"recurrent_ppo"`` or ``"ppo"``.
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
    :param env_kwargs: further keywords of the environment (see :func:`make_env_source`).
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
        raise ValueError(
            "acquisition_cost and low_level (--acquisition-cost, --low-level) are for BONN: "
            "the other algorithms observe everything"
        )
    params.update({k: v for k, v in flags.items() if v is not None})
    overrides = {k: parse_schedule(v) if k in SCHEDULED else v for k, v in (overrides or {}).items()}
    if "policy_kwargs" in overrides:
        overrides["policy_kwargs"] = {**params.get("policy_kwargs", {}), **overrides["policy_kwargs"]}
    params.update(overrides)
    if n_timesteps < 1:
        raise ValueError(f"timesteps must be >= 1, got {n_timesteps}")
    cls = ALGOS[algo]
    _check_keywords(cls, policy, params)
    source = make_env_source(env_id, epsilon, env_kwargs)
    if issubclass(cls, EpisodicPolicyGradient):
        return cls(policy, source, **params), n_timesteps
    return cls(policy, vectorize(source, n_envs=params.pop("n_envs", 1), seed=seed), **params), n_timesteps


def train(
    algo: str,
    env_id: str,
    progress_bar: bool = False,
    callback: MaybeCallback = None,
    tb_log_name: str | None = None,
    **kwargs: Any,
) -> BaseAlgorithm:
    """
    Build a model with :func:`build` and train it for the steps that :func:`build` returns.

    :param algo: ``"bonn"``, ``"rpg"``, ``"recurrent_ppo"`` or ``"ppo"``.
    :param env_id: the environment id.
    :param progress_bar: show a progress bar.
    :param callback: SB3 callback(s) for ``learn``.
    :param tb_log_name: the TensorBoard run's name (default: the algorithm's class name).
    :param kwargs: the other keywords of :func:`build`.
    :return: the trained model.
    """
    model, n_timesteps = build(algo, env_id, **kwargs)
    name = {"tb_log_name": tb_log_name} if tb_log_name is not None else {}
    return model.learn(n_timesteps, callback=callback, progress_bar=progress_bar, **name)


def load_model(path: str | Path) -> BaseAlgorithm:
    """
    Load a saved BONN, RPG, RecurrentPPO or PPO, whichever the file holds.

    :param path: a model saved by ``save``.
    """
    data, _, _ = load_from_zip_file(path, load_data=True)
    assert data is not None
    policy_class = data["policy_class"]
    for cls in ALGOS.values():
        if any(policy_class is alias for alias in cls.policy_aliases.values()):
            return cls.load(path)
    raise ValueError(f"{path} holds a {policy_class.__name__}, which is not a policy of {sorted(ALGOS)}")
