"""BONN's training wall time per step on the oracle maze, eager (the planner at every step) against
lazy (the planner on the acquisition steps only, ``lazy=True``), in the same run.

Both train from scratch on the maze's entry of benchmarks/hyperparams/bonn.yml (seed 0; the same
episodes and the same model, since the lazy maze changes only when the planner runs), in
interleaved rounds in one process, one torch thread. Each round gives the wall and CPU time per
environment step of each; the figure is the median over the rounds of the eager / lazy ratio.
The planner's readings are counted too (``info["planner_calls"]`` at each episode's end, summed),
with the acquisitions and the steps of the same episodes.

    python benchmarks/lazy_maze.py --timesteps 200000 --rounds 3
    python benchmarks/lazy_maze.py --timesteps 200000 --rounds 3 --no-batched   # DummyVecEnv of single mazes
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback

from sb3_bonn.benchmarks.runs import machine_description
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_json
from sb3_bonn.zoo import build

ENV_ID = "OracleMaze-v0"
LOW_LEVEL = ["surroundings"]  # the paper's setting (Section 5.5): y is the planner's instruction


class EpisodeCounts(BaseCallback):
    """The planner's readings, the acquisitions and the steps of the episodes that ended."""

    def __init__(self) -> None:
        super().__init__()
        self.planner_calls = self.acquisitions = self.steps = 0
        self._acquired: np.ndarray | None = None
        self._length: np.ndarray | None = None

    def _on_rollout_start(self) -> None:
        self._acquired = self._length = None  # every collection starts its episodes afresh

    def _on_step(self) -> bool:
        infos = self.locals["infos"]
        if self._acquired is None or self._length is None:
            self._acquired, self._length = np.zeros(len(infos), dtype=np.int64), np.zeros(len(infos), dtype=np.int64)
        self._acquired += [info["acquired"] for info in infos]
        self._length += 1
        for i in np.flatnonzero(self.locals["dones"]):
            self.planner_calls += int(infos[i]["planner_calls"])
            self.acquisitions += int(self._acquired[i])
            self.steps += int(self._length[i])
            self._acquired[i] = self._length[i] = 0
        return True


def run(lazy: bool, timesteps: int, batched: bool) -> dict[str, float]:
    """
    One training run from scratch: wall and CPU time per step, and the episodes' counts.

    :param lazy: train on the lazy maze.
    :param timesteps: the run's steps.
    :param batched: the batched maze (``False``: a ``DummyVecEnv`` of single mazes).
    """
    model, _ = build("bonn", ENV_ID, seed=0, low_level=LOW_LEVEL, overrides={"batched": batched}, env_kwargs={"lazy": lazy})
    counts = EpisodeCounts()
    start, cpu = time.perf_counter(), time.process_time()
    model.learn(timesteps, callback=counts)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    return {
        "us_per_step_wall": 1e6 * wall / model.num_timesteps,
        "us_per_step_cpu": 1e6 * cpu / model.num_timesteps,
        "steps": model.num_timesteps,
        "planner_calls_per_step": counts.planner_calls / counts.steps,
        "acquisitions_per_step": counts.acquisitions / counts.steps,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--timesteps", type=step_count, default=200_000, help="the steps of each run")
    parser.add_argument("--rounds", type=count(1), default=3)
    parser.add_argument("--no-batched", dest="batched", action="store_false", help="single mazes in a DummyVecEnv")
    parser.add_argument(
        "--out", default=None, help="default: results/lazy_maze.json (lazy_maze_single.json with --no-batched)"
    )
    args = parser.parse_args()
    out = args.out or str(Path(__file__).parent / "results" / ("lazy_maze.json" if args.batched else "lazy_maze_single.json"))
    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    start = time.perf_counter()
    rounds: dict[str, list[dict[str, float]]] = {"eager": [], "lazy": []}
    for r in range(args.rounds):
        for name in rounds:
            rounds[name].append(run(name == "lazy", args.timesteps, args.batched))
            last = rounds[name][-1]
            print(
                f"round {r + 1} {name}: {last['us_per_step_wall']:.1f} us/step wall, {last['us_per_step_cpu']:.1f} cpu; "
                f"planner {last['planner_calls_per_step']:.3f}, acquisitions {last['acquisitions_per_step']:.3f} a step",
                flush=True,
            )
    summary = {name: {key: [round(v[key], 3) for v in values] for key in values[0]} for name, values in rounds.items()}
    for clock in ("wall", "cpu"):
        ratios = [
            e[f"us_per_step_{clock}"] / z[f"us_per_step_{clock}"] for e, z in zip(rounds["eager"], rounds["lazy"], strict=True)
        ]
        summary[f"median_ratio_eager_to_lazy_{clock}"] = round(statistics.median(ratios), 3)
    record = {
        "machine": machine_description(),
        "command": "python benchmarks/lazy_maze.py " + " ".join(sys.argv[1:]),
        "wall_s": round(time.perf_counter() - start),
        "env": ENV_ID,
        "low_level": LOW_LEVEL,
        "batched": args.batched,
        "timesteps": args.timesteps,
        "rounds": args.rounds,
        "results": summary,
    }
    print(write_json(out, record))


if __name__ == "__main__":
    main()
