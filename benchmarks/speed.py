"""Training throughput on CartPole, side by side: BONN and R-PG against SB3's A2C (and RecurrentPPO).

The machines are shared and noisy, so the algorithms are timed in interleaved rounds in one
process and each is reported as a ratio to A2C measured in the same round; the median over
rounds is the figure. Every algorithm gets the same number of environments and one torch thread.

    python benchmarks/speed.py --n-envs 8 --timesteps 100000 --rounds 3 [--recurrent-ppo]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch as th
from stable_baselines3 import A2C
from stable_baselines3.common.env_util import make_vec_env

from sb3_bonn import BONN, RPG
from sb3_bonn.benchmarks.runs import machine_description
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_text

ENV_ID = "CartPole-v0"


def builders(n_envs: int, recurrent_ppo: bool) -> dict[str, tuple[Callable[[], Any], float]]:
    """
    The contenders, each built fresh with ``n_envs`` environments, with the share of the step budget they get.

    :param n_envs: parallel environments of every contender.
    :param recurrent_ppo: include sb3-contrib's RecurrentPPO.
    """
    contenders: dict[str, tuple[Callable[[], Any], float]] = {
        "A2C MlpPolicy": (lambda: A2C("MlpPolicy", make_vec_env(ENV_ID, n_envs=n_envs, seed=0), seed=0), 1.0),
        "BONN": (lambda: BONN("BonnPolicy", ENV_ID, acquisition_cost=0.5, n_envs=n_envs, seed=0), 1.0),
        "R-PG": (lambda: RPG("GruPolicy", ENV_ID, n_envs=n_envs, seed=0), 1.0),
    }
    if recurrent_ppo:
        from sb3_contrib import RecurrentPPO

        # Two orders of magnitude slower: a tenth of the budget still runs for a minute.
        contenders["RecurrentPPO (defaults)"] = (
            lambda: RecurrentPPO("MlpLstmPolicy", make_vec_env(ENV_ID, n_envs=n_envs, seed=0), seed=0),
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
    parser.add_argument("--n-envs", type=count(1), default=8)
    parser.add_argument("--timesteps", type=step_count, default=100_000)
    parser.add_argument("--rounds", type=count(1), default=3)
    parser.add_argument("--recurrent-ppo", action="store_true", help="also time sb3-contrib's RecurrentPPO (slow)")
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "speed.json"))
    args = parser.parse_args()
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")

    contenders = builders(args.n_envs, args.recurrent_ppo)
    rounds: list[dict[str, float]] = []
    wall = time.perf_counter()
    for r in range(args.rounds):
        measured = {name: steps_per_second(build, int(args.timesteps * share)) for name, (build, share) in contenders.items()}
        rounds.append(measured)
        print(f"round {r + 1}: " + ", ".join(f"{k} {v:,.0f} steps/s" for k, v in measured.items()), flush=True)
    wall = time.perf_counter() - wall

    reference = "A2C MlpPolicy"
    summary = {
        name: {
            "steps_per_s_median": statistics.median(m[name] for m in rounds),
            "ratio_to_a2c_median": statistics.median(m[name] / m[reference] for m in rounds),
        }
        for name in contenders
    }
    print(f"\n{ENV_ID}, n_envs={args.n_envs}, {args.timesteps} steps per run, {args.rounds} rounds, {wall:.0f} s")
    print(f"machine: {machine_description()}, one torch thread")
    print(f"{'algorithm':<26}{'steps/s (median)':>18}{'ratio to A2C':>14}")
    for name, s in summary.items():
        print(f"{name:<26}{s['steps_per_s_median']:>18,.0f}{s['ratio_to_a2c_median']:>14.2f}")
    write_text(
        args.out,
        json.dumps(
            {
                "env": ENV_ID,
                "n_envs": args.n_envs,
                "timesteps": args.timesteps,
                "rounds": rounds,
                "summary": summary,
                "wall_s": wall,
                "machine": f"{machine_description()}, {th.get_num_threads()} torch thread",
            },
            indent=2,
        ),
    )


if __name__ == "__main__":
    main()
