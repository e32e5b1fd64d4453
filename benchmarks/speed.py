"""Training throughput, side by side: BONN and R-PG against SB3's A2C (and RecurrentPPO).

The machines are shared and noisy, so the algorithms are timed in interleaved rounds in one
process and each is reported as a ratio to A2C (MlpPolicy, 8 DummyVecEnv environments, no memory)
measured in the same round; the median over rounds is the figure. BONN and R-PG train with the
settings of benchmarks/hyperparams (the fast path: batched environments where there are, the
numpy rollout step and BPTT), and BONN also on the reference path (the torch step and update,
8 DummyVecEnv environments), so that the speed-up of the fast path is measured in the same run.
One torch thread for all.

    python benchmarks/speed.py --envs CartPole-v0 Rooms3x3-v0 LunarLander-v3 --timesteps 100000 --rounds 3
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch as th
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

from sb3_bonn.benchmarks.runs import machine_description
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_json
from sb3_bonn.zoo import build

COSTS = {"CartPole-v0": 0.5, "Rooms3x3-v0": 1.0, "LunarLander-v3": 0.5}  # the paper's first BONN column
REFERENCE_PATH = {"policy_kwargs": {"fast": False}, "batched": False, "n_envs": 8}


def builders(env_id: str, recurrent_ppo: bool) -> dict[str, tuple[Callable[[], Any], float]]:
    """
    The contenders on ``env_id``, each built fresh, with the share of the step budget they get.

    :param env_id: the environment.
    :param recurrent_ppo: include sb3-contrib's RecurrentPPO (its defaults, 8 environments).
    """
    cost = COSTS.get(env_id, 0.5)

    def peer_env() -> VecEnv:
        # Unrendered, as the project's own environments are (a LunarLander made for rgb_array
        # keeps its engine particles and runs ten times slower).
        return make_vec_env(env_id, n_envs=8, seed=0, env_kwargs={"render_mode": None})

    dict_obs = isinstance(gym.make(env_id).observation_space, spaces.Dict)

    def a2c() -> A2C:
        return A2C("MultiInputPolicy" if dict_obs else "MlpPolicy", peer_env(), seed=0)

    contenders: dict[str, tuple[Callable[[], Any], float]] = {
        "A2C MlpPolicy": (a2c, 1.0),
        "BONN": (lambda: build("bonn", env_id, seed=0, acquisition_cost=cost)[0], 1.0),
        "BONN reference path": (
            lambda: build("bonn", env_id, seed=0, acquisition_cost=cost, overrides=REFERENCE_PATH)[0],
            0.5,
        ),
        "R-PG": (lambda: build("rpg", env_id, seed=0)[0], 1.0),
    }
    if recurrent_ppo:
        from sb3_contrib import RecurrentPPO

        # Two orders of magnitude slower: a tenth of the budget still runs for a minute.
        contenders["RecurrentPPO (defaults)"] = (
            lambda: RecurrentPPO("MultiInputLstmPolicy" if dict_obs else "MlpLstmPolicy", peer_env(), seed=0),
            0.1,
        )
    return contenders


def steps_per_second(build: Callable[[], Any], timesteps: int) -> float:
    """
    Environment steps per second of ``learn``, after a short warm-up run.

    :param build: makes the model.
    :param timesteps: steps timed.
    """
    model = build()
    model.learn(min(2_000, timesteps // 4))
    start_steps, start = model.num_timesteps, time.perf_counter()
    model.learn(timesteps, reset_num_timesteps=False)
    return (model.num_timesteps - start_steps) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["CartPole-v0"], help="environments (default: CartPole-v0)")
    parser.add_argument("--timesteps", type=step_count, default=100_000, help="steps timed per run (default: 100000)")
    parser.add_argument("--rounds", type=count(1), default=3, help="interleaved rounds (default: 3)")
    parser.add_argument("--recurrent-ppo", action="store_true", help="also time sb3-contrib's RecurrentPPO (slow)")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "speed.json"), help="the JSON written")
    args = parser.parse_args()
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")

    reference = "A2C MlpPolicy"
    report: dict[str, Any] = {"timesteps": args.timesteps, "rounds": args.rounds, "envs": {}}
    wall = time.perf_counter()
    for env_id in args.envs:
        contenders = builders(env_id, args.recurrent_ppo)
        rounds: list[dict[str, float]] = []
        for r in range(args.rounds):
            measured = {name: steps_per_second(make, int(args.timesteps * part)) for name, (make, part) in contenders.items()}
            rounds.append(measured)
            print(f"{env_id} round {r + 1}: " + ", ".join(f"{k} {v:,.0f} steps/s" for k, v in measured.items()), flush=True)
        summary = {
            name: {
                "steps_per_s_median": statistics.median(m[name] for m in rounds),
                "ratio_to_a2c_median": statistics.median(m[name] / m[reference] for m in rounds),
            }
            for name in contenders
        }
        report["envs"][env_id] = {"rounds": rounds, "summary": summary}
    wall = time.perf_counter() - wall
    report["wall_s"] = wall
    report["machine"] = f"{machine_description()}, {th.get_num_threads()} torch thread"
    print(f"\n{args.timesteps} steps per run, {args.rounds} rounds, {wall:.0f} s; machine: {report['machine']}")
    print(f"{'environment':<16}{'algorithm':<24}{'steps/s (median)':>18}{'ratio to A2C':>14}")
    for env_id, entry in report["envs"].items():
        for name, s in entry["summary"].items():
            print(f"{env_id:<16}{name:<24}{s['steps_per_s_median']:>18,.0f}{s['ratio_to_a2c_median']:>14.2f}")
    write_json(args.out, report)


if __name__ == "__main__":
    main()
