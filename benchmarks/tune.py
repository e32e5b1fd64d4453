"""One exploratory training run with hyperparameters changed from the files, for tuning.

Prints the training statistics every ``--every`` steps and a final evaluation on 100
stochastic episodes (evaluation seed 123), the way the tuning runs of benchmarks/TUNING.md
were measured; ``--eval-episodes`` takes more, to tell apart settings closer than 100 episodes'
standard error (Table 1 keeps the authors' 100).

    python benchmarks/tune.py --algo bonn --env CartPole-v0 --seed 0 --timesteps 3000000 \\
        --set learning_rate=lin_0.03 gamma=0.98 "policy_kwargs=dict(option_model='gru')"
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_bonn.cli import add_settings_flag, count, parse_low_level, step_count
from sb3_bonn.common.episodic import obs_fraction
from sb3_bonn.common.evaluation import evaluate
from sb3_bonn.zoo import make_env_source, train


class Progress(BaseCallback):
    """
    Print the last episodes' task reward and acquisition rate every ``every`` steps.

    :param every: steps between two lines.
    """

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every, self.next, self.start = every, every, time.perf_counter()

    def _on_step(self) -> bool:
        model: Any = self.model
        if model.num_timesteps >= self.next and model.ep_info_buffer:
            self.next += self.every
            reward = np.mean([e["r"] for e in model.ep_info_buffer])
            line = f"{model.num_timesteps} steps, {time.perf_counter() - self.start:.0f} s: reward {reward:.2f}"
            acquisitions = getattr(model, "ep_acquisition_buffer", None)
            if acquisitions:
                line += f", obs {obs_fraction(*zip(*acquisitions, strict=True)):.3f}"
            print(line, flush=True)
        return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--algo", choices=["bonn", "rpg"], required=True)
    parser.add_argument("--env", required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=step_count, required=True)
    parser.add_argument("--epsilon", type=float, default=0.0)
    parser.add_argument("--acquisition-cost", type=float)
    parser.add_argument("--low-level", nargs="+")
    parser.add_argument("--n-envs", type=count(1), help="parallel environments (default: the file's n_envs)")
    parser.add_argument("--every", type=step_count, default=100_000)
    parser.add_argument("--eval-episodes", type=count(1), default=100, help="episodes of the final evaluation")
    parser.add_argument("--save", help="where to save the trained model (.zip), for `sb3-bonn analyze`")
    add_settings_flag(parser)
    args = parser.parse_args()
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")

    overrides = dict(args.set)
    print(f"{args.algo} on {args.env}, seed {args.seed}, changed: {overrides}", flush=True)
    start = time.perf_counter()
    model = train(
        args.algo, args.env, timesteps=args.timesteps, seed=args.seed, acquisition_cost=args.acquisition_cost,
        low_level=parse_low_level(args.low_level), epsilon=args.epsilon, n_envs=args.n_envs, overrides=overrides,
        callback=Progress(args.every),
    )  # fmt: skip
    if args.save:
        model.save(args.save)
    result = evaluate(model, make_env_source(args.env, args.epsilon), n_eval_episodes=args.eval_episodes, seed=123)
    wall = time.perf_counter() - start
    print(f"EVAL after {wall:.0f} s on {args.eval_episodes} episodes: {json.dumps(result)}", flush=True)


if __name__ == "__main__":
    main()
