"""The wall time of the whole Table 1 (its peers and controls, 5 seeds), projected from measured rates.

Every kind of run of ``sb3-bonn benchmark table1`` (each row's R-PG, BONN at each lambda,
RecurrentPPO beside them, and BONN's two control gates at BONN's rate) is built with the
hyperparameter files' settings, as the sweep builds it, and trained for ``--probe`` steps after
``--warmup`` steps; its training steps/s over the probe, times the file's ``n_timesteps``, is its
projected training wall per run. The seeds of all kinds are then scheduled on ``--workers``
workers, longest first, as the sweep's progress line schedules them (:func:`time_left`). The
evaluation of each run (2 x 100 episodes) is not in the projection.

A probe early in training sees the episodes of an untrained policy: on CartPole they are short
and end often, on the rooms and the maze they are long. The rate of a whole run differs from the
probe's; where a whole run's wall was measured on this path it is printed beside.

    python benchmarks/table1_projection.py --seeds 5 --workers 2
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch as th

from sb3_bonn.benchmarks.runs import RunSpec, machine_description, time_left
from sb3_bonn.benchmarks.table1 import CONTROLS, table1_rows, table1_specs
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_text
from sb3_bonn.zoo import build

RESULTS = Path(__file__).parent / "results"
CONTROL_RATE = 0.1  # the controls' rate in a probe: the cost of a step hardly depends on it


def kinds() -> list[RunSpec]:
    """One run (seed 0) of every kind of Table 1: the learned runs and BONN's controls."""
    specs = table1_specs(table1_rows(), seeds=1)
    controls = [
        RunSpec(s.env, "bonn", 0, acquisition_cost=s.acquisition_cost, epsilon=s.epsilon, gate=gate, gate_rate=CONTROL_RATE)
        for s in specs
        if s.algo == "bonn"
        for gate in CONTROLS
    ]
    return specs + controls


def probe(spec: RunSpec, warmup: int, steps: int) -> dict[str, float | str]:
    """
    The steps/s of ``spec`` over ``steps`` steps after ``warmup`` steps, and its projected wall.

    :param spec: the run.
    :param warmup: steps trained before the clock starts.
    :param steps: steps timed.
    """
    model, n_timesteps = build(**spec.model_kwargs())
    model.learn(warmup)
    start, before = time.perf_counter(), model.num_timesteps
    model.learn(steps, reset_num_timesteps=False)
    rate = (model.num_timesteps - before) / (time.perf_counter() - start)
    return {"run": spec.run_name, "n_timesteps": n_timesteps, "steps_per_s": rate, "projected_wall_s": n_timesteps / rate}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=count(1), default=5)
    parser.add_argument("--workers", type=count(1), default=2)
    parser.add_argument("--warmup", type=step_count, default=20_000)
    parser.add_argument("--probe", type=step_count, default=100_000)
    parser.add_argument("--out", default=str(RESULTS / "table1_projection.json"))
    args = parser.parse_args()
    th.set_num_threads(1)
    start = time.perf_counter()
    rows = []
    for spec in kinds():
        row = probe(spec, args.warmup, args.probe)
        rows.append(row)
        print(f"{row['run']}: {row['steps_per_s']:,.0f} steps/s, {row['projected_wall_s']:,.0f} s a run", flush=True)
    walls = sorted((float(r["projected_wall_s"]) for r in rows for _ in range(args.seeds)), reverse=True)
    total = time_left([], walls, args.workers)
    summary = {
        "seeds": args.seeds, "workers": args.workers, "warmup": args.warmup, "probe": args.probe,
        "kinds": rows, "runs": len(walls), "projected_hours": total / 3600,
        "probe_wall_s": time.perf_counter() - start, "machine": machine_description(),
    }  # fmt: skip
    write_text(Path(args.out), json.dumps(summary, indent=2) + "\n")
    print(f"{len(walls)} runs on {args.workers} workers: {total / 3600:.1f} h projected ({summary['machine']})")


if __name__ == "__main__":
    main()
