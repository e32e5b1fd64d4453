"""Updates per second of BONN against the number of parallel environments, same episodes per update;
and with ``--measure steps``, the environment steps per second of the batched environments against
gymnasium's ``SyncVectorEnv`` of the single environment.

An update learns from ``n_episodes`` (32) complete episodes whatever ``n_envs`` is, so what
``n_envs`` changes is the wall time of an update: more environments batch more of the policy's
steps into one call, but the environments that finish their share early keep stepping until the
slowest episode ends (those steps are dropped). The figure is the ratio of updates per second to
that of ``--base`` environments, measured in interleaved rounds in one process, on the file's
hyperparameters of each environment.

    python benchmarks/envs_speed.py --envs CartPole-v0 Rooms3x3-v0 --n-envs 8 32 --timesteps 200000 --rounds 2

``--measure steps`` steps each environment with uniformly random actions (seeded) for
``--seconds`` of CPU time per measurement: the batched one (``sb3_bonn_envs.make_batched``) and the
``SyncVectorEnv`` of its single environment with the same SAME_STEP autoreset, the action
noise made as training makes it (``sb3_bonn.zoo.make_env_source``), and on CartPole without
noise gymnasium's own vector CartPole (``vector_entry_point``, NEXT_STEP autoreset: the
ceiling). Steps/s are given by wall time and by the process's CPU time (on a shared machine
the wall time counts the waits for a core too); each ratio is to the ``SyncVectorEnv`` measured
in the same round, the median over the interleaved rounds.

    python benchmarks/envs_speed.py --measure steps --envs CartPole-v0 Rooms3x3-v0 OracleMaze-v0 \
        --n-envs 8 32 128 256 --epsilon 0 0.25 --rounds 3 --seconds 0.5
"""

from __future__ import annotations

import argparse
import functools
import statistics
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium.vector import AutoresetMode, VectorEnv

from sb3_bonn.benchmarks.runs import machine_description
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_json
from sb3_bonn.zoo import make_env_source, train
from sb3_bonn_envs import make_batched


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


def steps_per_second(env: VectorEnv, seconds: float, seed: int = 0) -> tuple[float, float]:
    """
    Environment steps (copies x calls) per second of wall time and per second of this process's
    CPU time, of ``env`` under uniformly random actions. On a shared machine the wall time
    counts the waits for a core as well; the CPU time does not.

    :param env: the vector environment.
    :param seconds: how long to step it, in CPU time (a shared machine stretches the wall time).
    :param seed: the seed of the reset and of the actions.
    """
    env.reset(seed=seed)
    actions = np.random.default_rng(seed).integers(env.single_action_space.n, size=(512, env.num_envs))
    calls, start, cpu = 0, time.perf_counter(), time.process_time()
    while calls < 10 or time.process_time() - cpu < seconds:
        env.step(actions[calls % len(actions)])
        calls += 1
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    env.close()
    return calls * env.num_envs / wall, calls * env.num_envs / cpu


def step_peers(env_id: str, n_envs: int, epsilon: float) -> dict[str, Callable[[], VectorEnv]]:
    """
    The vector environments measured against each other: the batched one, the ``SyncVectorEnv``
    of the single environment, and gymnasium's vector CartPole where it applies.

    :param env_id: the environment id.
    :param n_envs: the copies.
    :param epsilon: the action noise.
    """
    source = make_env_source(env_id, epsilon)
    make = functools.partial(gym.make, source) if isinstance(source, str) else source
    peers = {
        "batched": functools.partial(make_batched, env_id, n_envs, epsilon=epsilon),
        "sync": lambda: gym.vector.SyncVectorEnv([make] * n_envs, autoreset_mode=AutoresetMode.SAME_STEP),
    }
    if env_id.startswith("CartPole") and epsilon == 0.0:
        peers["gymnasium_vector"] = functools.partial(gym.make_vec, env_id, n_envs, vectorization_mode="vector_entry_point")
    return peers


def step_summary(values: list[tuple[float, float]], sync: list[tuple[float, float]]) -> dict:
    """
    The rounds of one peer: its steps/s by wall and CPU time, and the median ratios to the
    ``SyncVectorEnv`` of the same rounds.

    :param values: the peer's (wall, cpu) steps/s, one pair a round.
    :param sync: the ``SyncVectorEnv``'s, the same rounds.
    """
    summary: dict = {}
    for k, clock in enumerate(("wall", "cpu")):
        summary[f"steps_per_s_{clock}"] = [round(v[k]) for v in values]
        ratios = [v[k] / s[k] for v, s in zip(values, sync, strict=True)]
        summary[f"median_ratio_to_sync_{clock}"] = round(statistics.median(ratios), 2)
    return summary


def measure_steps(args: argparse.Namespace) -> dict:
    """
    Steps per second of every peer at every number of copies, in interleaved rounds.

    :param args: the command line.
    """
    results: dict = {}
    for env_id in args.envs:
        for epsilon in args.epsilon:
            if make_batched(env_id, 1) is None:
                raise SystemExit(f"{env_id} has no batched form")
            rows = results.setdefault(f"{env_id} eps {epsilon}", {})
            for n in args.n_envs:
                rounds: dict[str, list[tuple[float, float]]] = {}
                for r in range(args.rounds):
                    for name, build in step_peers(env_id, n, epsilon).items():
                        rounds.setdefault(name, []).append(steps_per_second(build(), args.seconds, seed=r))
                    print(
                        f"{env_id} eps {epsilon} n_envs={n} round {r + 1} (steps/s wall, cpu): "
                        + ", ".join(f"{k} {v[-1][0]:,.0f} {v[-1][1]:,.0f}" for k, v in rounds.items()),
                        flush=True,
                    )
                rows[str(n)] = {name: step_summary(values, rounds["sync"]) for name, values in rounds.items()}
    return results


def measure_updates(args: argparse.Namespace) -> dict:
    """
    BONN's updates per second at every number of environments, in interleaved rounds.

    :param args: the command line.
    """
    if args.base not in args.n_envs:
        raise SystemExit(f"--base {args.base} must be one of --n-envs {args.n_envs}")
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
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--measure", choices=["updates", "steps"], default="updates")
    parser.add_argument("--envs", nargs="+", default=["CartPole-v0", "Rooms3x3-v0"])
    parser.add_argument("--n-envs", nargs="+", type=count(1), default=[8, 32])
    parser.add_argument("--base", type=count(1), default=8, help="updates: the number of environments the ratios are to")
    parser.add_argument("--timesteps", type=step_count, default=200_000, help="updates: the steps of each run")
    parser.add_argument("--epsilon", nargs="+", type=float, default=[0.0], help="steps: the action noise levels")
    parser.add_argument("--seconds", type=float, default=0.5, help="steps: the CPU seconds each measurement steps")
    parser.add_argument("--rounds", type=count(1), default=2)
    parser.add_argument("--out", default=None, help="default: results/envs_speed.json, or envs_speed_steps.json")
    args = parser.parse_args()
    name = "envs_speed.json" if args.measure == "updates" else "envs_speed_steps.json"
    out = args.out or str(Path(__file__).parent / "results" / name)
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    start = time.perf_counter()
    results = measure_updates(args) if args.measure == "updates" else measure_steps(args)
    record = {
        "machine": machine_description(),
        "command": "python benchmarks/envs_speed.py " + " ".join(sys.argv[1:]),
        "wall_s": round(time.perf_counter() - start),
        "rounds": args.rounds,
        **({"timesteps": args.timesteps} if args.measure == "updates" else {"seconds": args.seconds}),
        "results": results,
    }
    print(write_json(out, record))


if __name__ == "__main__":
    main()
