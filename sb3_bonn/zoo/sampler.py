"""
Optuna samplers of BONN's and R-PG's hyperparameters, in rl-zoo3's form: a sampler
``(trial, n_actions, n_envs, additional_args) -> constructor keywords`` and a converter from a
trial's parameters to the keywords as a hyperparameter file writes them (``--trial-id`` and the
written settings of a study).

The ranges hold the settings of ``benchmarks/hyperparams`` (CartPole: rate 0.03 held for half the
training, gamma 0.98, states of 5; the rooms and LunarLander: 0.001-0.005, states of 32-64).
``cost_delay + cost_warmup`` stays below 1, so BONN never refuses a sampled schedule of lambda.
The sampled ``policy_kwargs`` replace the entry's, as the zoo's samplers' do.
"""

from __future__ import annotations

from typing import Any

import optuna
from rl_zoo3.exp_manager import ExperimentManager

from sb3_bonn.bonn import BONN
from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.rpg import RPG
from sb3_bonn.zoo import _keywords, parse_schedule

# The learning rate's schedules: constant, rl-zoo3's linear decay, and held for half the training
# then decayed (the CartPole settings' lin_<rate>_from_0.5).
SCHEDULES = {"constant": None, "linear": "lin_{}", "held_half": "lin_{}_from_0.5"}
POLICY_KEYS = ("n_x", "n_y", "n_gru", "option_model", "n_repr", "log_std_init")


def convert_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """
    A trial's parameters as the hyperparameter files write them: ``gamma`` from
    ``one_minus_gamma``, the learning rate as a number or a schedule string, the policy's sizes
    in ``policy_kwargs``.

    :param sampled: ``trial.params``.
    :return: the hyperparameters, schedules as strings (``lin_0.01``, ``lin_0.01_from_0.5``).
    """
    params = dict(sampled)
    if "one_minus_gamma" in params:
        params["gamma"] = 1.0 - params.pop("one_minus_gamma")
    schedule = SCHEDULES[params.pop("lr_schedule", "constant")]
    if schedule is not None:
        params["learning_rate"] = schedule.format(params["learning_rate"])
    policy_kwargs = {k: params.pop(k) for k in POLICY_KEYS if k in params}
    if policy_kwargs:
        params["policy_kwargs"] = policy_kwargs
    return params


EPISODES = (8, 16, 32, 64, 128, 256)


def episode_choices(n_envs: int) -> list[int]:
    """
    The batch sizes a trial may take: :data:`EPISODES` from ``n_envs`` up. Fewer episodes than
    environments would leave copies stepping without recording (a batched environment steps
    every copy), at the trial's expense; a study keeps one ``n_envs``, so one list of choices.

    :param n_envs: the trial's environments.
    """
    return [n for n in EPISODES if n >= n_envs] or [n_envs]


def _sample_common(trial: optuna.Trial, cls: type[EpisodicPolicyGradient], n_envs: int, n_actions: int) -> None:
    """
    The shared algorithm's hyperparameters (and the fast path's, once the constructor takes
    them); for continuous actions (the zoo's ``n_actions`` is the ``Box``'s size, 0 otherwise) the
    Gaussian actor's initial log standard deviation as well.
    """
    if n_actions > 0:
        trial.suggest_float("log_std_init", -2.0, 1.0)
    trial.suggest_float("learning_rate", 3e-4, 0.1, log=True)
    trial.suggest_categorical("lr_schedule", list(SCHEDULES))
    trial.suggest_categorical("n_episodes", episode_choices(n_envs))
    one_minus_gamma = trial.suggest_float("one_minus_gamma", 1e-3, 0.3, log=True)
    trial.set_user_attr("gamma", 1.0 - one_minus_gamma)
    trial.suggest_float("ent_coef", 1e-5, 0.05, log=True)
    # Several epochs of clipped updates on one batch (the training-speed work): sampled as soon as
    # the algorithm takes them, so a study run before it keeps its parameters.
    keywords = _keywords(cls)
    if "n_epochs" in keywords:
        trial.suggest_categorical("n_epochs", [1, 2, 4, 8])
    if "clip_range" in keywords:
        trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3])


def preprocess_schedules(hyperparams: dict[str, Any]) -> dict[str, Any]:
    """
    BONN's and R-PG's learning rate as the zoo builds schedules (``lin_<rate>``, constants), or
    the project's ``lin_<rate>_from_<fraction>``, a rate held for the first fraction of the
    training (:class:`~sb3_bonn.zoo.HeldLinearSchedule`), which the zoo does not know. Their
    ``clip_range`` is a number, not a schedule, and stays one.

    :param hyperparams: the hyperparameters (changed in place).
    :return: ``hyperparams``.
    """
    rate = hyperparams.get("learning_rate")
    if isinstance(rate, str) and "_from_" in rate:
        hyperparams["learning_rate"] = parse_schedule(rate)
    elif rate is not None:
        hyperparams.update(ExperimentManager._preprocess_schedules({"learning_rate": rate}))
    return hyperparams


def _finish(trial: optuna.Trial) -> dict[str, Any]:
    """The trial's parameters as constructor keywords, schedules built as the files' are."""
    return preprocess_schedules(convert_params(trial.params))


def sample_bonn_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    BONN: the shared algorithm's hyperparameters, the sizes of ``BonnPolicy`` (``n_x``, ``n_y``,
    ``n_gru``, Section 5.1) and its option model (Sections 4.1 and 5.2), the bonus on the gate's
    entropy and the schedule of lambda (``cost_delay``, then ``cost_warmup``).

    :param trial: the Optuna trial.
    :param n_actions: the zoo's size of a ``Box`` action space (here the joint ``(sigma, a)``), 0 for
        discrete actions: above 0 the actor's ``log_std_init`` is sampled too.
    :param n_envs: the zoo's number of environments (the batch sizes from it up: :func:`episode_choices`).
    :param additional_args: the zoo's other arguments (unused).
    :return: constructor keywords.
    """
    _sample_common(trial, BONN, n_envs, n_actions)
    for name in ("n_x", "n_y", "n_gru"):
        trial.suggest_categorical(name, [5, 10, 16, 32, 64])
    trial.suggest_categorical("option_model", ["gru", "linear"])
    trial.suggest_float("gate_ent_coef", 1e-4, 0.2, log=True)
    trial.suggest_float("cost_warmup", 0.0, 0.6)
    trial.suggest_float("cost_delay", 0.0, 0.4)
    return _finish(trial)


def sample_rpg_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
    """
    R-PG: the shared algorithm's hyperparameters and the sizes of ``GruPolicy``.

    :param trial: the Optuna trial.
    :param n_actions: the zoo's size of a ``Box`` action space, 0 for discrete actions: above 0 the
        actor's ``log_std_init`` is sampled too.
    :param n_envs: the zoo's number of environments (the batch sizes from it up: :func:`episode_choices`).
    :param additional_args: the zoo's other arguments (unused).
    :return: constructor keywords.
    """
    _sample_common(trial, RPG, n_envs, n_actions)
    trial.suggest_categorical("n_repr", [8, 16, 32, 64])
    trial.suggest_categorical("n_gru", [8, 16, 32, 64])
    return _finish(trial)
