"""Evaluation in the paper's terms: task reward and the fraction of steps that acquired y."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.evaluation import evaluate_policy

from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.common.rollout import EpisodeTally, obs_fraction
from sb3_bonn.common.vec_env import EnvSource, vectorize


def evaluation_seed(training_seed: int | None) -> int | None:
    """
    The seed a trained run is evaluated on, ``10_000 + training_seed``: its evaluation episodes are
    then not the ones the training started from, as they would be on the training's own seed.

    :param training_seed: the seed the run was trained with (``None``: an unseeded evaluation).
    """
    return None if training_seed is None else 10_000 + training_seed


def evaluate(
    model: BaseAlgorithm,
    env: EnvSource,
    n_eval_episodes: int = 100,
    deterministic: bool = False,
    n_envs: int = 8,
    seed: int | None = None,
) -> dict[str, float]:
    """
    Run ``n_eval_episodes`` episodes and report them as the paper's Table 1 does (Section 5):
    the task reward, without the acquisition cost, and ``%obs``.

    :param model: a trained BONN or RPG, or any SB3 model (such as a peer trained on the full
        observation, which then observes at every step).
    :param env: an id (or a function making an environment), an environment or a ``VecEnv``;
        an id or an unwrapped environment is
        wrapped the way the model was trained (same acquisition cost and ``low_level``).
    :param n_eval_episodes: number of episodes (the authors used 100).
    :param deterministic: use the most likely choices instead of sampling (the paper samples).
    :param n_envs: parallel copies of an id.
    :param seed: seed of the environments and of torch's generator, for a reproducible result.
    :return: ``reward_mean``, ``reward_std`` (task reward per episode), ``obs_fraction``
        (acquisitions / steps, averaged over episodes; 1.0 for R-PG), ``acquisitions_mean``
        and ``length_mean``.
    """
    if n_eval_episodes < 1:
        raise ValueError(f"n_eval_episodes must be >= 1, got {n_eval_episodes}")
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if seed is not None:
        th.manual_seed(seed)
    n_envs = min(n_envs, n_eval_episodes)
    if isinstance(model, EpisodicPolicyGradient):
        vec_env = model.prepare_env(env, n_envs=n_envs, seed=seed)
    else:
        vec_env = vectorize(env, n_envs=n_envs, seed=seed)
    tally = EpisodeTally(vec_env.num_envs)
    episodes: list[tuple[float, float, int]] = []

    def on_step(local: dict[str, Any], _: dict[str, Any]) -> None:
        i, info = local["i"], local["info"]
        tally.add(i, info.get("task_reward", local["reward"]), info.get("acquired", 1))
        if local["done"]:
            episodes.append(tally.close(i))

    evaluate_policy(model, vec_env, n_eval_episodes, deterministic=deterministic, callback=on_step, warn=False)
    rewards, acquisitions, lengths = (np.array(column) for column in zip(*episodes, strict=True))
    return {
        "reward_mean": float(rewards.mean()),
        "reward_std": float(rewards.std()),
        "obs_fraction": obs_fraction(acquisitions, lengths),
        "acquisitions_mean": float(acquisitions.mean()),
        "length_mean": float(lengths.mean()),
    }
