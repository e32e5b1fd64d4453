"""When each training run first cleared a reward: steps and wall time, read from its TensorBoard logs.

SB3 logs ``rollout/ep_rew_mean`` (the task reward of the last episodes) and ``time/fps`` (steps
per second since ``learn`` began, so that steps / fps is the time since then) after every update;
the first update at which the reward reaches ``--threshold`` gives both figures.

    python benchmarks/curves.py runs/tb/*/BONN_1 --threshold 195
"""

from __future__ import annotations

import argparse
import statistics
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def first_clear(run: str | Path, threshold: float) -> tuple[int, float] | None:
    """
    The steps and the seconds of training at the first update whose ``rollout/ep_rew_mean`` is
    at least ``threshold`` (``None`` if none is).

    :param run: a TensorBoard run folder.
    :param threshold: the reward to reach.
    """
    events = EventAccumulator(str(run), size_guidance={"scalars": 0})
    events.Reload()
    fps = {e.step: e.value for e in events.Scalars("time/fps")}
    for event in events.Scalars("rollout/ep_rew_mean"):
        if event.value >= threshold and fps.get(event.step):
            return event.step, event.step / fps[event.step]
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", help="TensorBoard run folders")
    parser.add_argument("--threshold", type=float, default=195.0, help="the reward to reach (default: 195)")
    args = parser.parse_args()
    walls = []
    for run in args.runs:
        found = first_clear(run, args.threshold)
        if found is None:
            print(f"{run}: never reached {args.threshold}")
        else:
            print(f"{run}: {args.threshold} first reached after {found[0]:,} steps, {found[1]:.0f} s")
            walls.append(found[1])
    if walls:
        print(f"median {statistics.median(walls):.0f} s over {len(walls)} of {len(args.runs)} runs")


if __name__ == "__main__":
    main()
