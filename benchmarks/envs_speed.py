"""Updates per second of BONN against the number of parallel environments, same episodes per update.

An update learns from ``n_episodes`` (32) complete episodes whatever ``n_envs`` is, so what
``n_envs`` changes is the wall time of an update: more environments batch more of the policy's
steps into one call, but the environments that finish their share early keep stepping until the
slowest episode ends (those steps are dropped). The figure is the ratio of updates per second to
that of ``--base`` environments, measured in interleaved rounds in one process, on the file's
hyperparameters of each environment.

    python benchmarks/envs_speed.py --envs CartPole-v0 Rooms3x3-v0 --n-envs 8 32 --timesteps 200000 --rounds 2
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings
from pathlib import Path

import torch as th

from sb3_bonn.benchmarks.runs import machine_description
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_text
from sb3_bonn.zoo import train


def updates_per_second(env_id: str, n_envs: int, timesteps: int) -> tuple[float, float]:
    """
    Updates per second and environment steps per update of one BONN training run from scratch.

    :param env_id: the environment id.
    :param n_envs: parallel environments.
    :param timesteps: steps of the run.
    """
    start = time.perf_counter()
    model = train("bonn", env_id, timesteps=timesteps, seed=0, n_envs=n_envs)
    wall = time.perf_counter() - start
    return model._n_updates / wall, model.num_timesteps / model._n_updates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["CartPole-v0", "Rooms3x3-v0"])
    parser.add_argument("--n-envs", nargs="+", type=count(1), default=[8, 32])
    parser.add_argument("--base", type=count(1), default=8, help="the number of environments the ratios are to")
    parser.add_argument("--timesteps", type=step_count, default=200_000)
    parser.add_argument("--rounds", type=count(1), default=2)
    parser.add_argument("--out", default=str(Path(__file__).parent / "results" / "envs_speed.json"))
    args = parser.parse_args()
    if args.base not in args.n_envs:
        parser.error(f"--base {args.base} must be one of --n-envs {args.n_envs}")
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    results = {}
    for env_id in args.envs:
        rounds: dict[int, list[tuple[float, float]]] = {n: [] for n in args.n_envs}
        for r in range(args.rounds):
            for n in args.n_envs:
                rounds[n].append(updates_per_second(env_id, n, args.timesteps))
                print(f"{env_id} round {r + 1} n_envs={n}: {rounds[n][-1][0]:.2f} updates/s", flush=True)
        results[env_id] = {
            str(n): {
                "updates_per_s": [round(u, 3) for u, _ in rounds[n]],
                "steps_per_update": round(statistics.mean(s for _, s in rounds[n])),
                "median_ratio_to_base": round(
                    statistics.median(u / b for (u, _), (b, _) in zip(rounds[n], rounds[args.base], strict=True)), 3
                ),
            }
            for n in args.n_envs
        }
    record = {"machine": machine_description(), "timesteps": args.timesteps, "rounds": args.rounds, "results": results}
    write_text(args.out, json.dumps(record, indent=2) + "\n")
    print(json.dumps(record, indent=2))


if __name__ == "__main__":
    main()
