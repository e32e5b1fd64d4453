"""Benchmark sweeps: independent training runs in parallel processes, resumable, one CSV line a run."""

from __future__ import annotations

import csv
import dataclasses
import json
import multiprocessing
import os
import platform
import time
import warnings
from collections.abc import Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

FIELDS = [
    "key", "env", "epsilon", "algo", "lambda", "low_level", "seed", "reward_mean", "reward_std", "obs_fraction",
    "det_reward_mean", "det_obs_fraction", "timesteps", "wall_s",
]  # fmt: skip
EVAL_EPISODES = 100  # the authors' protocol


@dataclass(frozen=True)
class RunSpec:
    """
    One training run of a sweep.

    :param env: environment id.
    :param algo: ``"bonn"``, ``"rpg"`` or ``"recurrent_ppo"``.
    :param seed: the seed.
    :param acquisition_cost: lambda (BONN).
    :param epsilon: action noise.
    :param low_level: what goes to ``x`` (BONN; ``None``: blind).
    :param timesteps: training steps (``None``: the hyperparameter file's).
    :param gate: BONN's acquisition gate: ``"learned"``, or a control, ``"coin"`` or ``"periodic"``.
    :param gate_rate: the acquisition rate of a control gate.
    """

    env: str
    algo: str
    seed: int
    acquisition_cost: float | None = None
    epsilon: float = 0.0
    low_level: tuple[Any, ...] | None = None
    timesteps: int | None = None
    gate: str = "learned"
    gate_rate: float | None = None

    @property
    def key(self) -> str:
        """A stable name of the run: what a restarted sweep matches finished lines by."""
        return json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))

    @property
    def label(self) -> str:
        """The algorithm's name in tables: ``bonn``, ``bonn-coin``, ``rpg``, ..."""
        return self.algo if self.gate == "learned" else f"{self.algo}-{self.gate}"


def execute(spec: RunSpec, tensorboard_log: str | None = None, hyperparams: str | None = None) -> dict[str, Any]:
    """Train and evaluate one run (in a worker process, one torch thread) and return its CSV row."""
    import torch as th

    from sb3_bonn.cli import make_env_source, train
    from sb3_bonn.common.evaluation import evaluate

    th.set_num_threads(1)
    warnings.filterwarnings("ignore")
    start = time.perf_counter()
    model = train(
        spec.algo,
        spec.env,
        timesteps=spec.timesteps,
        seed=spec.seed,
        acquisition_cost=spec.acquisition_cost,
        low_level=list(spec.low_level) if spec.low_level is not None else None,
        epsilon=spec.epsilon,
        tensorboard_log=tensorboard_log,
        hyperparams=hyperparams,
        overrides={"policy_kwargs": {"gate": spec.gate, "gate_rate": spec.gate_rate}} if spec.gate != "learned" else None,
    )
    wall = time.perf_counter() - start
    env = make_env_source(spec.env, spec.epsilon)
    stochastic = evaluate(model, env, n_eval_episodes=EVAL_EPISODES, seed=10_000 + spec.seed)
    deterministic = evaluate(model, env, n_eval_episodes=EVAL_EPISODES, deterministic=True, seed=10_000 + spec.seed)
    return {
        "key": spec.key,
        "env": spec.env,
        "epsilon": spec.epsilon,
        "algo": spec.label,
        "lambda": spec.acquisition_cost if spec.acquisition_cost is not None else "",
        "low_level": " ".join(map(str, spec.low_level)) if spec.low_level else "",
        "seed": spec.seed,
        "reward_mean": stochastic["reward_mean"],
        "reward_std": stochastic["reward_std"],
        "obs_fraction": stochastic["obs_fraction"],
        "det_reward_mean": deterministic["reward_mean"],
        "det_obs_fraction": deterministic["obs_fraction"],
        "timesteps": model.num_timesteps,
        "wall_s": round(wall, 1),
    }


def read_results(path: str | Path) -> list[dict[str, str]]:
    """The finished runs of a results file; a line cut short by a stopped sweep is not a result."""
    path = Path(path)
    if not path.exists():
        return []
    with path.open(newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != FIELDS:
            raise ValueError(f"{path} is not a results file of this version (columns {reader.fieldnames}): move it away")
        rows = list(reader)
    return [r for r in rows if None not in r and all(r.get(k) not in (None, "") for k in ("key", "reward_mean", "wall_s"))]


def _append(path: Path, row: dict[str, Any]) -> None:
    """Append one finished run, whole, and flush it to disk before anything else happens."""
    new = not path.exists() or path.stat().st_size == 0
    with path.open("a", newline="") as f:
        if not new and not _ends_with_newline(path):
            f.write("\n")  # a line cut short by a stop is closed off, so the next one stays whole
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)
        f.flush()
        os.fsync(f.fileno())


def _ends_with_newline(path: Path) -> bool:
    with path.open("rb") as f:
        f.seek(-1, os.SEEK_END)
        return f.read(1) == b"\n"


def run_sweep(
    specs: Sequence[RunSpec],
    results: str | Path,
    workers: int | None = None,
    tensorboard_log: str | None = None,
    hyperparams: str | None = None,
    log: Any = print,
) -> list[dict[str, str]]:
    """
    Run every spec not already in ``results``, ``workers`` processes at a time, appending each
    finished run to the CSV as soon as it ends, with a progress line of runs done and time left.

    :param specs: the runs.
    :param results: the CSV file of finished runs (read first, to skip what is done).
    :param workers: parallel processes (default: the number of cores).
    :param tensorboard_log: one TensorBoard folder for every run.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :param log: where progress lines go.
    :return: the rows of every spec, from this sweep or an earlier one.
    """
    results = Path(results)
    results.parent.mkdir(parents=True, exist_ok=True)
    done = {r["key"] for r in read_results(results)}
    todo = [s for s in dict.fromkeys(specs) if s.key not in done]
    total = len(set(specs))
    workers = workers or os.cpu_count() or 1
    log(f"{total - len(todo)} of {total} runs already in {results}; {len(todo)} to go with {workers} workers")
    start = time.perf_counter()
    finished = 0
    if todo:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending: dict[Future[dict[str, Any]], RunSpec] = {
                pool.submit(execute, spec, tensorboard_log, hyperparams): spec for spec in todo
            }
            while pending:
                complete, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in complete:
                    spec = pending.pop(future)
                    row = future.result()
                    _append(results, row)
                    finished += 1
                    elapsed = time.perf_counter() - start
                    left = elapsed / finished * (len(todo) - finished)
                    log(
                        f"[{total - len(todo) + finished}/{total}] {spec.env} eps={spec.epsilon} {spec.label} "
                        f"lambda={spec.acquisition_cost} seed={spec.seed}: reward {row['reward_mean']:.1f}, "
                        f"obs {row['obs_fraction']:.3f} ({row['wall_s']:.0f} s); {elapsed:.0f} s elapsed, ~{left:.0f} s left"
                    )
    keys = {s.key for s in specs}
    return [r for r in read_results(results) if r["key"] in keys]


def machine_description() -> str:
    """The processor model and core count, for the record beside every measured figure."""
    model = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith("model name")]
        model = names[0] if names else model
    return f"{model}, {os.cpu_count()} cores"


def group(rows: Iterable[dict[str, str]], *fields: str) -> dict[tuple[str, ...], list[dict[str, str]]]:
    """Rows grouped by the values of ``fields``, in first-seen order."""
    out: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in rows:
        out.setdefault(tuple(r[f] for f in fields), []).append(r)
    return out


# --------------------------------------------------------------------------- Table 1
# (env, epsilon, algo, lambda) -> the paper's (reward, %obs) (Table 1; anchors of this project).
PAPER_TABLE1: dict[tuple[str, float, str, float | None], tuple[float, float]] = {
    ("CartPole-v0", 0.0, "rpg", None): (200.0, 1.0),
    ("CartPole-v0", 0.0, "bonn", 0.5): (199.7, 0.06),
    ("CartPole-v0", 0.0, "bonn", 1.0): (190.3, 0.05),
    ("CartPole-v0", 0.25, "rpg", None): (196.0, 1.0),
    ("CartPole-v0", 0.25, "bonn", 0.5): (181.6, 0.26),
    ("CartPole-v0", 0.25, "bonn", 1.0): (172.2, 0.20),
    ("Rooms3x3-v0", 0.0, "rpg", None): (-3.3, 1.0),
    ("Rooms3x3-v0", 0.0, "bonn", 1.0): (-7.4, 0.36),
    ("Rooms3x3-v0", 0.25, "rpg", None): (-14.9, 1.0),
    ("Rooms3x3-v0", 0.25, "bonn", 1.0): (-16.3, 0.61),
    ("LunarLander-v3", 0.0, "rpg", None): (227.3, 1.0),
    ("LunarLander-v3", 0.0, "bonn", 0.5): (221.2, 0.16),
    ("LunarLander-v3", 0.0, "bonn", 5.0): (210.5, 0.06),
    ("LunarLander-v3", 0.25, "rpg", None): (109.3, 1.0),
    ("LunarLander-v3", 0.25, "bonn", 0.5): (91.6, 0.07),
    ("LunarLander-v3", 0.25, "bonn", 5.0): (90.4, 0.04),
}
CONTROLS = ("coin", "periodic")


def table1_rows(selection: Sequence[str] | None = None) -> list[tuple[str, float]]:
    """
    The (env, epsilon) rows of Table 1, optionally filtered by ``ENV`` or ``ENV:EPSILON`` names.

    :raises ValueError: for a name that matches no row.
    """
    rows = list(dict.fromkeys((env, eps) for env, eps, _, _ in PAPER_TABLE1))
    if not selection:
        return rows
    chosen = []
    for name in selection:
        env, _, eps = name.partition(":")
        match = [r for r in rows if r[0] == env and (not eps or r[1] == float(eps))]
        if not match:
            raise ValueError(f"{name!r} is not a row of Table 1: choose from {sorted({f'{e}:{p}' for e, p in rows})}")
        chosen += [r for r in match if r not in chosen]
    return chosen


def table1_specs(rows: Sequence[tuple[str, float]], seeds: int, timesteps: int | None = None) -> list[RunSpec]:
    """The learned runs of Table 1 (R-PG, BONN, and RecurrentPPO beside them) for ``rows``."""
    specs = []
    for env, eps in rows:
        for seed in range(seeds):
            for (e, p, algo, cost), _ in PAPER_TABLE1.items():
                if (e, p) == (env, eps):
                    specs.append(RunSpec(env, algo, seed, acquisition_cost=cost, epsilon=eps, timesteps=timesteps))
            specs.append(RunSpec(env, "recurrent_ppo", seed, epsilon=eps, timesteps=timesteps))
    return specs


def control_specs(bonn_rows: Iterable[dict[str, str]]) -> list[RunSpec]:
    """
    The controls of each finished BONN run: the same architecture and budget with the learned
    gate replaced by a coin, and by a fixed period, acquiring at the rate BONN was measured at.
    """
    specs = []
    for r in bonn_rows:
        spec = RunSpec(**json.loads(r["key"]))
        rate = max(float(r["obs_fraction"]), 1e-3)
        specs += [dataclasses.replace(spec, gate=gate, gate_rate=round(rate, 4)) for gate in CONTROLS]
    return specs
