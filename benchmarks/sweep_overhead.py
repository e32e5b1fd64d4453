"""Ray Tune's cost on a sweep: the same CartPole-v0 R-PG runs on the same workers, swept by Ray Tune
(:func:`sb3_bonn.benchmarks.sweep.run_sweep`, a local Ray started and stopped inside the measured
wall) and by a standard-library process pool of as many spawned workers (the way the sweeps ran
before Ray: each run's settings built first, then :func:`~sb3_bonn.benchmarks.runs.execute` in the
pool, each row appended as it ends), side by side; the rounds alternate which goes first, so that a
change in the machine's load falls on both.

    python benchmarks/sweep_overhead.py --runs 8 --workers 2 --timesteps 50000 --rounds 2
"""

from __future__ import annotations

import argparse
import multiprocessing
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import torch as th

from sb3_bonn.benchmarks.runs import RunSpec, append_row, check_specs, execute, machine_description, with_settings
from sb3_bonn.benchmarks.sweep import run_sweep as ray_sweep
from sb3_bonn.cli import count, step_count
from sb3_bonn.common.output import write_json

RESULTS = Path(__file__).parent / "results" / "sweep_overhead.json"


def pool_sweep(specs: list[RunSpec], results: Path, workers: int, log: Callable[[str], None]) -> list[dict[str, Any]]:
    """
    The peer: the runs in a pool of ``workers`` spawned processes, each row appended as it ends.

    :param specs: the runs.
    :param results: the CSV the rows are appended to.
    :param workers: processes at a time.
    :param log: where progress lines go.
    """
    specs = [with_settings(s) for s in specs]
    check_specs(specs)
    rows = []
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        for future in as_completed([pool.submit(execute, spec) for spec in specs]):
            rows.append(future.result())
            append_row(results, rows[-1])
            log(f"{len(rows)} of {len(specs)}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=count(1), default=8, help="R-PG seeds 0 .. runs - 1")
    parser.add_argument("--workers", type=count(1), default=2)
    parser.add_argument("--timesteps", type=step_count, default=50_000, help="training steps of every run")
    parser.add_argument("--rounds", type=count(1), default=2)
    parser.add_argument("--out", default=str(RESULTS), help="the JSON of the walls written")
    args = parser.parse_args()
    th.set_num_threads(1)

    specs = [RunSpec("CartPole-v0", "rpg", seed, timesteps=args.timesteps) for seed in range(args.runs)]
    sweeps = {"pool": pool_sweep, "ray": ray_sweep}
    walls: dict[str, list[float]] = {name: [] for name in sweeps}
    for round_ in range(args.rounds):
        order = list(sweeps) if round_ % 2 == 0 else list(reversed(sweeps))
        for name in order:
            with tempfile.TemporaryDirectory() as folder:
                start = time.perf_counter()
                rows = sweeps[name](specs, Path(folder) / "runs.csv", workers=args.workers, log=lambda _: None)
                walls[name].append(time.perf_counter() - start)
                assert len(rows) == len(specs)
            print(f"round {round_ + 1}, {name}: {walls[name][-1]:.1f} s", flush=True)
    ratio = sum(walls["ray"]) / sum(walls["pool"])
    summary = {"runs": args.runs, "workers": args.workers, "timesteps": args.timesteps, "walls_s": walls,
               "ray_over_pool": round(ratio, 3), "machine": machine_description()}  # fmt: skip
    print(write_json(args.out, summary))


if __name__ == "__main__":
    main()
