"""Benchmark sweeps: independent training runs in parallel processes, resumable, one CSV line a run."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import heapq
import io
import json
import multiprocessing
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sb3_bonn.common.output import pyplot, write_text
from sb3_bonn.common.wrappers import check_cost
from sb3_bonn.zoo import build, load_hyperparams, make_env_source

FIELDS = [
    "key", "env", "epsilon", "algo", "lambda", "low_level", "seed", "reward_mean", "reward_std", "obs_fraction",
    "det_reward_mean", "det_obs_fraction", "timesteps", "wall_s", "machine",
]  # fmt: skip
EVAL_EPISODES = 100  # the authors' protocol
CHECKPOINT_EVERY = 600.0  # seconds between two checkpoints of a run (:func:`execute`)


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
    :param settings: a fingerprint of the hyperparameters the run trains with (:func:`with_settings`;
        a sweep fills it in), so that a changed hyperparameter file does not match older runs.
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
    settings: str | None = None

    @property
    def key(self) -> str:
        """A stable name of the run: what a restarted sweep matches finished lines by."""
        return json.dumps(asdict(self), sort_keys=True, separators=(",", ":"))

    def model_kwargs(self) -> dict[str, Any]:
        """The keywords of :func:`sb3_bonn.zoo.build` and :func:`~sb3_bonn.zoo.train` for this run."""
        gate = {"policy_kwargs": {"gate": self.gate, "gate_rate": self.gate_rate}} if self.gate != "learned" else None
        return {
            "algo": self.algo, "env_id": self.env, "timesteps": self.timesteps, "seed": self.seed,
            "acquisition_cost": self.acquisition_cost, "epsilon": self.epsilon, "overrides": gate,
            "low_level": list(self.low_level) if self.low_level is not None else None,
        }  # fmt: skip

    @property
    def label(self) -> str:
        """The algorithm's name in tables: ``bonn``, ``bonn-coin``, ``rpg``, ..."""
        return self.algo if self.gate == "learned" else f"{self.algo}-{self.gate}"

    @property
    def run_name(self) -> str:
        """
        The run's TensorBoard name, e.g. ``CartPole-v0_eps0.25_bonn-coin_lambda0.5_rate0.23_seed0``:
        one folder per run, told apart by what it is rather than by the order the workers started
        (SB3 appends ``_1``, or ``_2`` for a run trained again).
        """
        parts = [self.env, f"eps{self.epsilon:g}", self.label]
        if self.acquisition_cost is not None:
            parts.append(f"lambda{self.acquisition_cost:g}")
        if self.low_level:
            parts.append("x=" + "-".join(map(str, self.low_level)))
        if self.gate_rate is not None:
            parts.append(f"rate{self.gate_rate:g}")
        if self.timesteps is not None:
            parts.append(f"steps{self.timesteps}")
        return "_".join([*parts, f"seed{self.seed}"])


def with_settings(spec: RunSpec, hyperparams: str | None = None) -> RunSpec:
    """
    ``spec`` with the fingerprint of the hyperparameters it trains with: the entry of its
    algorithm's file for its environment, with the variants of its setting applied.

    :param spec: the run.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    """
    low_level = list(spec.low_level) if spec.low_level is not None else None
    params = load_hyperparams(spec.algo, spec.env, hyperparams, spec.epsilon, spec.acquisition_cost, low_level)
    text = json.dumps(params, sort_keys=True, default=repr)
    return dataclasses.replace(spec, settings=hashlib.sha256(text.encode()).hexdigest()[:12])


def execute(
    spec: RunSpec,
    tensorboard_log: str | None = None,
    hyperparams: str | None = None,
    checkpoint: str | Path | None = None,
) -> dict[str, Any]:
    """
    Train and evaluate one run (in a worker process, one torch thread) and return its CSV row.

    With ``checkpoint``, a BONN or R-PG run saves itself there between two updates every
    :data:`CHECKPOINT_EVERY` seconds and, if the file is there when it starts, goes on from it
    as if it had never stopped (:mod:`sb3_bonn.common.checkpoint`); its wall time is then the
    training time of the parts that made the model. A RecurrentPPO run, whose rollouts carry
    episodes from one update to the next, always trains from the start.

    :param spec: the run.
    :param tensorboard_log: the TensorBoard folder.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :param checkpoint: the run's checkpoint file.
    """
    import torch as th

    from sb3_bonn.common.checkpoint import learn_resumable
    from sb3_bonn.common.episodic import EpisodicPolicyGradient
    from sb3_bonn.common.evaluation import evaluate, evaluation_seed

    th.set_num_threads(1)
    # Deprecations (CartPole-v0 is out of date) would repeat in every worker; a run's own
    # warnings, such as hyperparameters missing for its environment, stay.
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    start = time.perf_counter()
    model, n_timesteps = build(**spec.model_kwargs(), tensorboard_log=tensorboard_log, hyperparams=hyperparams)
    before = 0.0
    if checkpoint is not None and isinstance(model, EpisodicPolicyGradient):
        model, before = learn_resumable(model, n_timesteps, checkpoint, CHECKPOINT_EVERY, tb_log_name=spec.run_name)
    else:
        model.learn(n_timesteps, tb_log_name=spec.run_name)
    wall = before + time.perf_counter() - start
    env = make_env_source(spec.env, spec.epsilon)
    seed = evaluation_seed(spec.seed)
    stochastic = evaluate(model, env, n_eval_episodes=EVAL_EPISODES, seed=seed)
    deterministic = evaluate(model, env, n_eval_episodes=EVAL_EPISODES, deterministic=True, seed=seed)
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
        "machine": machine_description(),  # wall times compare only on one machine
    }


def read_results(path: str | Path) -> list[dict[str, str]]:
    """
    The finished runs of a results file. Each run is one line (no field holds a newline), read
    on its own, so that a line cut short by a stopped sweep is dropped without touching the next.

    :param path: the results CSV (no file: no runs).
    """
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    if not lines:
        return []
    header = next(csv.reader(lines[:1]))
    if header != FIELDS:
        raise ValueError(f"{path} is not a results file of this version (columns {header}): move it away")
    rows = []
    for line in lines[1:]:
        try:
            values = next(csv.reader([line]), [])
        except csv.Error:
            continue
        row = dict(zip(FIELDS, values, strict=False))
        if len(values) == len(FIELDS) and row["key"].startswith("{") and row["key"].endswith("}") and row["wall_s"]:
            rows.append(row)
    return rows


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


def check_specs(specs: Iterable[RunSpec], hyperparams: str | None = None) -> None:
    """
    Build (without training) one model of every distinct setting among ``specs``, so that a bad
    environment, ``low_level`` or hyperparameter fails here, before hours of other runs.

    :param specs: the runs.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :raises ValueError: naming the first run that cannot be built, and why.
    """
    for spec in dict.fromkeys(dataclasses.replace(s, seed=0) for s in specs):
        try:
            model, _ = build(**spec.model_kwargs(), hyperparams=hyperparams)
        except Exception as error:
            raise ValueError(f"run {spec.label} on {spec.env} (epsilon {spec.epsilon}) cannot be built: {error}") from error
        assert model.env is not None
        model.env.close()


def time_left(going: Sequence[tuple[float, float]], queued: Sequence[float], workers: int) -> float:
    """
    The wall time a sweep has left if every run to go takes its expected time: each run still
    going has its expected time less its age left, and each queued run, in order, takes the first
    worker to free up.

    :param going: ``(expected wall time, age)`` of each run still going.
    :param queued: the expected wall time of each run not started yet, in the order they start.
    :param workers: the parallel processes.
    :return: seconds until the last run ends.
    """
    free = [max(0.0, expected - age) for expected, age in going] + [0.0] * max(0, workers - len(going))
    heapq.heapify(free)
    for expected in queued:
        heapq.heapreplace(free, free[0] + expected)
    return max(free, default=0.0)


def checkpoint_path(results: Path, spec: RunSpec) -> Path:
    """
    Where a sweep keeps the checkpoint of a run: ``<results>.checkpoints/<the key's digest>.pkl``,
    beside the results file, so that one sweep's runs never take up another's.

    :param results: the sweep's results file.
    :param spec: the run, with its settings (:func:`with_settings`).
    """
    digest = hashlib.sha256(spec.key.encode()).hexdigest()[:16]
    return results.with_name(f"{results.stem}.checkpoints") / f"{digest}.pkl"


def run_kind(key: str) -> str:
    """
    A run's key without its seed and its control gate's rate (each control seed has its own):
    the seeds of one setting, whose wall times are alike.

    :param key: :attr:`RunSpec.key`.
    """
    return json.dumps({k: v for k, v in json.loads(key).items() if k not in ("seed", "gate_rate")}, sort_keys=True)


def run_sweep(
    specs: Sequence[RunSpec],
    results: str | Path,
    workers: int | None = None,
    tensorboard_log: str | None = None,
    hyperparams: str | None = None,
    log: Callable[[str], None] = print,
    runner: Callable[[RunSpec, str | None, str | None, Path], dict[str, Any]] = execute,
) -> list[dict[str, str]]:
    """
    Run every spec not already in ``results`` under the same hyperparameters (:func:`with_settings`:
    a run trained under other settings of the files is trained again), ``workers`` processes at a
    time, appending each finished run to the CSV as soon as it ends, with a progress line of runs
    done and time left (:func:`time_left`).
    Every setting is built once first (:func:`check_specs`). A run that fails is logged and the
    others go on; the sweep raises at the end, naming the failed runs. Each run keeps its
    checkpoint in the folder ``<results>.checkpoints`` (:func:`checkpoint_path`) until its line
    is written, so that a sweep stopped mid-run goes on from the run's last checkpoint.

    :param specs: the runs.
    :param results: the CSV file of finished runs (read first, to skip what is done).
    :param workers: parallel processes (default: the number of cores).
    :param tensorboard_log: one TensorBoard folder for every run.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :param log: where progress lines go.
    :param runner: what trains and evaluates one run in a worker (default :func:`execute`), a
        module-level function so that a spawned process can import it; it is given the run, the
        TensorBoard folder, the hyperparameters and the run's checkpoint file.
    :return: the rows of every spec, from this sweep or an earlier one.
    :raises RuntimeError: after the sweep, if any run failed.
    """
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    results = Path(results)
    specs = [with_settings(s, hyperparams) for s in specs]
    rows = read_results(results)
    done = {r["key"] for r in rows}
    todo = [s for s in dict.fromkeys(specs) if s.key not in done]
    total = len(set(specs))
    workers = workers or os.cpu_count() or 1
    plural = "s" * (workers != 1)
    log(f"{total - len(todo)} of {total} runs already in {results}; {len(todo)} to go with {workers} worker{plural}")
    check_specs(todo, hyperparams)
    results.parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    finished = 0  # runs of this sweep
    # A run is expected to take its kind's mean wall time, the file's earlier runs counted (a
    # resumed sweep knows its BONN runs' length before its first BONN run ends), else the mean of all.
    # Walls compare only on one machine: another machine's runs count only for a kind with none here.
    here = machine_description()
    kind_walls: dict[str, list[float]] = {}
    elsewhere: dict[str, list[float]] = {}
    for r in rows:
        (kind_walls if r["machine"] == here else elsewhere).setdefault(run_kind(r["key"]), []).append(float(r["wall_s"]))

    def expected(spec: RunSpec) -> float:
        kind = run_kind(spec.key)
        known = kind_walls.get(kind) or elsewhere.get(kind)
        if not known:  # every wall of both machines (a union of the dicts would drop one side of a kind on both)
            known = [w for walls in (kind_walls, elsewhere) for ws in walls.values() for w in ws]
        return sum(known) / len(known)

    failed: list[str] = []
    if todo:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending: dict[Future[dict[str, Any]], RunSpec] = {
                pool.submit(runner, spec, tensorboard_log, hyperparams, checkpoint_path(results, spec)): spec for spec in todo
            }
            began: dict[Future[dict[str, Any]], float] = {}  # the runs going: when each started
            while pending:
                # The pool starts runs in the order they were submitted, one as each worker frees up.
                for future in list(pending)[:workers]:
                    began.setdefault(future, time.perf_counter())
                complete, _ = wait(pending, return_when=FIRST_COMPLETED)
                # Every run that ended is taken off before any is logged: the time left after the
                # first of several ending together must not count the others as still going.
                ended = [(future, pending.pop(future)) for future in complete]
                for future, _ in ended:
                    began.pop(future, None)  # runs shorter than a turn of this loop were never seen going
                for future, spec in ended:
                    try:
                        row = future.result()
                    except Exception as error:  # the other runs go on; this one is reported at the end
                        failed.append(f"{spec.key}: {error!r}")
                        log(f"FAILED {spec.env} eps={spec.epsilon} {spec.label} seed={spec.seed}: {error!r}")
                        continue
                    _append(results, row)
                    checkpoint_path(results, spec).unlink(missing_ok=True)  # only once its line is safe
                    finished += 1
                    kind_walls.setdefault(run_kind(spec.key), []).append(float(row["wall_s"]))
                    now = time.perf_counter()
                    elapsed = now - start
                    # From the runs' own times, not the sweep's: after a restart the first run to
                    # end is one of several going, and elapsed / finished would count it alone.
                    going = [(expected(pending[f]), now - t) for f, t in began.items()]
                    queued = [expected(s) for f, s in pending.items() if f not in began]
                    left = time_left(going, queued, workers)
                    log(
                        f"[{total - len(todo) + finished}/{total}] {spec.env} eps={spec.epsilon} {spec.label} "
                        f"lambda={spec.acquisition_cost} seed={spec.seed}: reward {row['reward_mean']:.1f}, "
                        f"obs {row['obs_fraction']:.3f} ({row['wall_s']:.0f} s); {elapsed:.0f} s elapsed, ~{left:.0f} s left"
                    )
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(todo)} runs failed (the others are in {results}):\n" + "\n".join(failed))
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
    """
    Rows grouped by the values of ``fields``, in first-seen order.

    :param rows: rows of a results file.
    :param fields: the columns the rows are grouped by.
    """
    out: dict[tuple[str, ...], list[dict[str, str]]] = {}
    for r in rows:
        out.setdefault(tuple(r[f] for f in fields), []).append(r)
    return out


# --------------------------------------------------------------------------- Table 1
# (env, epsilon, algo, lambda) -> the paper's (reward, %obs), from its Table 1.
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

    :param selection: names of rows (``None`` or empty: every row).
    :raises ValueError: for a name that matches no row.
    """
    rows = list(dict.fromkeys((env, eps) for env, eps, _, _ in PAPER_TABLE1))
    if not selection:
        return rows
    chosen = []
    for name in selection:
        env, _, eps = name.partition(":")
        try:
            epsilon = float(eps) if eps else None
        except ValueError:
            raise ValueError(f"{name!r}: the part after ':' must be an epsilon, a number") from None
        match = [r for r in rows if r[0] == env and (epsilon is None or r[1] == epsilon)]
        if not match:
            raise ValueError(f"{name!r} is not a row of Table 1: choose from {sorted({f'{e}:{p}' for e, p in rows})}")
        chosen += [r for r in match if r not in chosen]
    return chosen


TABLE1_ALGOS = ("rpg", "recurrent_ppo", "bonn")  # the learned runs of a row; BONN brings its controls


def table1_specs(
    rows: Sequence[tuple[str, float]], seeds: int, timesteps: int | None = None, algos: Sequence[str] = TABLE1_ALGOS
) -> list[RunSpec]:
    """
    The learned runs of Table 1 (R-PG, BONN, and RecurrentPPO beside them) for ``rows``.

    :param rows: ``(env, epsilon)`` rows (:func:`table1_rows`).
    :param seeds: seeds ``0 .. seeds - 1`` of every run.
    :param timesteps: override every run's budget (``None``: the files').
    :param algos: which of :data:`TABLE1_ALGOS` to run.
    :raises ValueError: for an algorithm that is not one of them.
    """
    unknown = sorted(set(algos) - set(TABLE1_ALGOS))
    if unknown:
        raise ValueError(f"{unknown} not among the algorithms of Table 1: choose from {list(TABLE1_ALGOS)}")
    specs = []
    for env, eps in rows:
        for seed in range(seeds):
            for (e, p, algo, cost), _ in PAPER_TABLE1.items():
                if (e, p) == (env, eps):
                    specs.append(RunSpec(env, algo, seed, acquisition_cost=cost, epsilon=eps, timesteps=timesteps))
            specs.append(RunSpec(env, "recurrent_ppo", seed, epsilon=eps, timesteps=timesteps))
    return [s for s in specs if s.algo in algos]


def control_specs(bonn_rows: Iterable[dict[str, str]]) -> list[RunSpec]:
    """
    The controls of each finished BONN run: the same architecture and budget with the learned
    gate replaced by a coin, and by a fixed period, acquiring at the rate BONN was measured at.

    :param bonn_rows: the results-file rows of finished BONN runs.
    """
    specs = []
    for r in bonn_rows:
        fields = json.loads(r["key"])
        if fields["low_level"] is not None:
            fields["low_level"] = tuple(fields["low_level"])  # JSON gives a list: specs must hash
        spec = RunSpec(**fields)
        rate = max(float(r["obs_fraction"]), 1e-3)
        specs += [dataclasses.replace(spec, gate=gate, gate_rate=round(rate, 4)) for gate in CONTROLS]
    return specs


def _mean_std(values: Sequence[float]) -> str:
    if not values:
        return "-"
    mean = sum(values) / len(values)
    std = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
    return f"{mean:.4g} ± {std:.2g}"


def current_room_limit(env: str, epsilon: float) -> float | None:
    """
    The best expected return of an agent that sees only its current room, on a rooms
    environment (:func:`sb3_bonn_envs.room_tour_return`): the ceiling of R-PG and BONN there.

    :param env: the environment id.
    :param epsilon: the action noise.
    :return: the limit, or ``None`` for an environment that is not made of rooms.
    """
    from sb3_bonn_envs import room_tour_return, rooms_per_side

    if not env.startswith("Rooms"):
        return None
    return room_tour_return(rooms_per_side(env), epsilon)


def table1_verdict(
    env: str, epsilon: float, algo: str, cost: float | None, reward: float, obs: float, bonn_reward: float | None = None
) -> str:
    """
    Whether a row's mean over seeds reaches its target (benchmarks/README.md): ``"yes"``, ``"no"``,
    or ``"-"`` for a row without one (the RecurrentPPO peer, or a row the paper does not have).

    - BONN: reward >= the paper's at obs_fraction <= the paper's.
    - R-PG: within 2% of the paper's reward or better; on the rooms, within 1.0 of the
      current-room-only limit at the row's epsilon (the paper's figures were means over few
      episodes).
    - A control (``bonn-coin``, ``bonn-periodic``): BONN's mean reward on the same row and seeds above it.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param algo: the results file's algorithm name.
    :param cost: lambda (``None`` for the peers without one).
    :param reward: the row's mean reward over seeds.
    :param obs: the row's mean obs_fraction over seeds.
    :param bonn_reward: the learned BONN's mean reward on the same row and lambda, over the seeds the
        control has (controls).
    """
    if algo in (f"bonn-{c}" for c in CONTROLS):
        return "-" if bonn_reward is None else ("yes" if bonn_reward > reward else "no")
    paper = PAPER_TABLE1.get((env, epsilon, algo, cost))
    if paper is None:
        return "-"
    if algo == "bonn":
        return "yes" if reward >= paper[0] and obs <= paper[1] else "no"
    limit = current_room_limit(env, epsilon)
    if limit is not None:
        return "yes" if reward >= limit - 1.0 else "no"
    return "yes" if reward >= paper[0] - 0.02 * abs(paper[0]) else "no"


def table1_report(results: Sequence[dict[str, str]], wall_s: float | None = None, ran: int | None = None) -> str:
    """
    Table 1 as Markdown: mean ± std over seeds beside the paper's value and whether the row's
    target is met, the peers and the controls on the same rows, and for the rooms the exact
    limits of the environments.

    :param results: the rows of the results file.
    :param wall_s: the wall time of the sweep that wrote the report.
    :param ran: how many runs that sweep trained (the rest were in the file already).
    """
    from sb3_bonn_envs import full_knowledge_return, rooms_per_side

    lines = [
        "# Table 1, reproduced",
        "",
        f"{EVAL_EPISODES} stochastic evaluation episodes per run (the authors' protocol), the deterministic "
        "policy beside; mean ± std over seeds. Reward is the task reward, without the acquisition cost; "
        "obs is acquisitions / steps. Met: BONN >= the paper's reward at <= its obs; R-PG within 2% of "
        "the paper's (the rooms: within 1.0 of the current-room limit); a control: BONN above it on the same seeds. "
        "The coin's deterministic columns are left out: below a rate of 0.5 its most likely choice is never to look.",
        "",
        "| env | ε | algo | λ | seeds | reward | obs | det. reward | det. obs | paper | met | steps | wall s/run |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = {"rpg": 0, "recurrent_ppo": 1, "bonn": 2, "bonn-coin": 3, "bonn-periodic": 4}

    def position(item: tuple[tuple[str, ...], list[dict[str, str]]]) -> tuple[Any, ...]:
        env, eps, algo, cost = item[0]
        return env, float(eps), float(cost or 0), order.get(algo, len(order))

    grouped = sorted(group(results, "env", "epsilon", "algo", "lambda").items(), key=position)
    by_seed = {key: {r["seed"]: float(r["reward_mean"]) for r in rs} for key, rs in grouped}

    def bonn_on_seeds(env: str, eps: str, cost: str, rs: list[dict[str, str]]) -> float | None:
        # A control is judged against BONN on its own seeds: a row whose controls are still
        # running would otherwise be judged against seeds the controls have not reached.
        bonn = by_seed.get((env, eps, "bonn", cost), {})
        rewards = [bonn[r["seed"]] for r in rs if r["seed"] in bonn]
        return sum(rewards) / len(rewards) if rewards else None

    for (env, eps, algo, cost), rs in grouped:
        values = {k: [float(r[k]) for r in rs] for k in ("reward_mean", "obs_fraction", "det_reward_mean",
                                                           "det_obs_fraction", "timesteps", "wall_s")}  # fmt: skip
        paper = PAPER_TABLE1.get((env, float(eps), algo, float(cost) if cost else None))
        met = table1_verdict(
            env, float(eps), algo, float(cost) if cost else None, sum(values["reward_mean"]) / len(rs),
            sum(values["obs_fraction"]) / len(rs), bonn_on_seeds(env, eps, cost, rs),
        )  # fmt: skip
        det = ["-", "-"] if algo == "bonn-coin" else [_mean_std(values[k]) for k in ("det_reward_mean", "det_obs_fraction")]
        lines.append(
            f"| {env} | {eps} | {algo} | {cost or '-'} | {len(rs)} | {_mean_std(values['reward_mean'])} | "
            f"{_mean_std(values['obs_fraction'])} | {det[0]} | {det[1]} | "
            f"{f'{paper[0]} at {paper[1]:.0%}' if paper else '-'} | "
            f"{met} | {sum(values['timesteps']) / len(rs):.0f} | {sum(values['wall_s']) / len(rs):.0f} |"
        )
    rooms = sorted({(r["env"], float(r["epsilon"])) for r in results if r["env"].startswith("Rooms")})
    if rooms:
        lines += ["", "Exact limits of the rooms (`sb3_bonn_envs.limits`):", ""]
        for env, eps in rooms:
            lines.append(
                f"- {env}, ε = {eps}: knowing the map and the goal: {full_knowledge_return(rooms_per_side(env), eps):.2f}; "
                f"seeing only the current room: {current_room_limit(env, eps):.2f}"
            )
    # Wall times compare only on one machine: each run names its own.
    machines = sorted(group(results, "machine").items(), key=lambda item: -len(item[1]))
    where = [f"{len(rs)} on {m} ({sum(float(r['wall_s']) for r in rs):.0f} s)" for (m,), rs in machines]
    run_seconds = sum(float(r["wall_s"]) for r in results)
    lines += ["", f"The {len(results)} runs took {run_seconds:.0f} s of training in all (one core each), "
                  + (f"on {machines[0][0][0]}." if len(machines) == 1 else f"{', '.join(where)}.")]  # fmt: skip
    if wall_s is not None:
        trained = f"trained {ran} of them" if ran is not None else "ran"
        lines.append(f"The sweep that wrote this report {trained} in {wall_s:.0f} s of wall time.")
    return "\n".join(lines) + "\n"


RESULTS_DIR = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
QUICK_TIMESTEPS = 50_000


def run_table1(
    seeds: int = 5,
    rows: Sequence[str] | None = None,
    workers: int | None = None,
    quick: bool = False,
    timesteps: int | None = None,
    out: str | Path = RESULTS_DIR,
    tensorboard_log: str | None = None,
    log: Callable[[str], None] = print,
    algos: Sequence[str] = TABLE1_ALGOS,
) -> Path:
    """
    ``sb3-bonn benchmark table1``: train and evaluate the rows of Table 1 with their peers, then
    the coin and fixed-period controls at the rate each BONN run was measured at.

    :param seeds: seeds per run.
    :param rows: ``ENV`` or ``ENV:EPSILON`` names (default: every row).
    :param algos: which of :data:`TABLE1_ALGOS` to run (``"bonn"`` with its controls); the report
        holds every finished run of the results file all the same.
    :param workers: parallel processes (default: the number of cores).
    :param quick: one seed on a short budget, to check the machinery (written apart).
    :param timesteps: override every run's budget.
    :param out: the results folder.
    :param tensorboard_log: one TensorBoard folder for every run.
    :param log: where progress lines go.
    :return: the Markdown table written.
    """
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    selected = table1_rows(rows)
    table1_specs(selected, 1, algos=algos)  # a bad algorithm name fails here, before any run
    if quick:
        seeds, timesteps = 1, timesteps or QUICK_TIMESTEPS
    out = Path(out)
    name = "table1_quick" if quick else "table1"
    start = time.perf_counter()
    results = out / f"{name}.csv"
    before = len(read_results(results))
    failures: list[str] = []

    def sweep(specs: list[RunSpec]) -> list[dict[str, str]]:
        """The finished rows of ``specs``; a failed run is kept for the end, the rest go on."""
        try:
            run_sweep(specs, results, workers, tensorboard_log, log=log)
        except RuntimeError as error:
            failures.append(str(error))
        keys = {with_settings(s).key for s in specs}
        return [r for r in read_results(results) if r["key"] in keys]

    learned = sweep(table1_specs(selected, seeds, timesteps, algos))
    sweep(control_specs(r for r in learned if r["algo"] == "bonn"))
    report = out / f"{name}.md"
    ran = len(read_results(results)) - before
    # Every row of the results file on this sweep's budget, not only this sweep's rows: a sweep
    # of some rows keeps the others in the report.
    budget = [r for r in read_results(results) if json.loads(r["key"])["timesteps"] == timesteps]
    write_text(report, table1_report(budget, time.perf_counter() - start, ran))
    log(f"wrote {results} and {report}")
    if failures:
        raise RuntimeError("\n".join(failures))
    return report


# --------------------------------------------------------------------------- Pareto front
# (env, epsilon) -> the paper's point of Section 5.3, (reward, obs_fraction): the x = position
# agent's "about -18 at 16%" on the 2 x 2 rooms with action noise.
PAPER_PARETO: dict[tuple[str, float], tuple[float, float]] = {("Rooms2x2-v0", 0.25): (-18.0, 0.16)}


def dominates(a: tuple[float, float], b: tuple[float, float]) -> bool:
    """
    Whether the point ``a`` = ``(obs_fraction, reward)`` dominates ``b``: as few or fewer looks
    and as much or more reward.

    :param a: the point that may dominate.
    :param b: the point judged.
    """
    return a[0] <= b[0] and a[1] >= b[1]


def undominated(points: Iterable[tuple[float, float]], by: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """
    The points ``(obs_fraction, reward)`` that no point of ``by`` dominates (:func:`dominates`).

    :param points: the points to judge.
    :param by: the points they are judged against.
    """
    return [p for p in points if not any(dominates(q, p) for q in by)]


def _setting(split: str) -> str:
    """A results row's ``low_level`` as the name of its setting: ``blind`` or ``x=<keys>``."""
    return "blind" if not split else "x=" + split.replace(" ", "+")


def _mean_points(rows: Iterable[dict[str, str]]) -> dict[str, dict[float, tuple[float, float]]]:
    """The BONN rows' mean ``(obs_fraction, reward)`` for each setting and lambda: the points of the fronts."""
    points: dict[str, dict[float, tuple[float, float]]] = {}
    for (algo, split, cost), rs in group(rows, "algo", "low_level", "lambda").items():
        if algo == "bonn":
            obs, reward = (sum(float(r[k]) for r in rs) / len(rs) for k in ("obs_fraction", "reward_mean"))
            points.setdefault(_setting(split), {})[float(cost)] = (obs, reward)
    return points


def pareto_report(rows: Sequence[dict[str, str]], env: str, epsilon: float) -> str:
    """
    The Pareto sweep as Markdown: each (setting, lambda) point as mean ± std over seeds, and the
    targets of Section 5.3 judged from the runs: which blind points no point of the other setting
    dominates, on the means and seed by seed, and whether that setting reaches the paper's point.

    :param rows: the sweep's rows of its results file.
    :param env: the environment id.
    :param epsilon: the action noise.
    """
    bonn = [r for r in rows if r["algo"] == "bonn"]
    settings = list(dict.fromkeys(_setting(r["low_level"]) for r in sorted(bonn, key=lambda r: r["low_level"])))
    costs = sorted({float(r["lambda"]) for r in bonn})
    runs = {(_setting(split), float(cost)): rs for (split, cost), rs in group(bonn, "low_level", "lambda").items()}

    def cell(rs: Sequence[dict[str, str]] | None) -> str:
        if not rs:
            return "-"
        rewards, obs = ([float(r[k]) for r in rs] for k in ("reward_mean", "obs_fraction"))
        return f"{_mean_std(rewards)} at {_mean_std(obs)} ({len(rs)} seeds)"

    def shown(cost: float, o: float, r: float) -> str:
        return f"λ {cost:g}: {r:.2f} at {o:.3f}"

    lines = [
        f"# Reward against cost: {env}, ε = {epsilon}",
        "",
        f"{EVAL_EPISODES} stochastic evaluation episodes per run; reward mean ± std over seeds at obs "
        "(acquisitions / steps) mean ± std. A point dominates another with as few or fewer looks and as "
        "much or more reward.",
        "",
        "| λ | " + " | ".join(settings) + " |",
        "|---" * (len(settings) + 1) + "|",
    ]
    lines += [f"| {cost:g} | " + " | ".join(cell(runs.get((s, cost))) for s in settings) + " |" for cost in costs]
    rpg = [float(r["reward_mean"]) for r in rows if r["algo"] == "rpg"]
    if rpg:
        lines.append(f"| R-PG (obs 1) | {_mean_std(rpg)} ({len(rpg)} seeds) |" + " |" * (len(settings) - 1))
    limit = current_room_limit(env, epsilon)
    if limit is not None:
        lines.append(f"| current-room limit (obs 1) | {limit:.2f} |" + " |" * (len(settings) - 1))
    lines.append("")
    paper = PAPER_PARETO.get((env, epsilon))
    means = _mean_points(bonn)
    by_seed = sorted(group(bonn, "seed").items(), key=lambda item: int(item[0][0]))

    def blind_left(points: dict[str, dict[float, tuple[float, float]]], other: str) -> str:
        left = [(c, *p) for c, p in points["blind"].items() if undominated([p], list(points[other].values()))]
        return ", ".join(shown(*x) for x in left) if left else "none"

    for other in (s for s in settings if s != "blind"):
        lines.append(
            f"- {other} against blind, on the means: blind points no {other} point dominates: {blind_left(means, other)}."
        )
        per_seed = [f"seed {seed}: {blind_left(pts, other)}" for (seed,), rs in by_seed
                    if "blind" in (pts := _mean_points(rs)) and other in pts]  # fmt: skip
        lines.append(
            f"- The same seed by seed (each seed's blind runs against its {other} runs): " + "; ".join(per_seed) + "."
        )
        if paper is not None:
            reached = [(c, o, r) for c, (o, r) in means[other].items() if o <= paper[1] and r >= paper[0]]
            lines.append(
                f"- The paper's point, about {paper[0]:g} at <= {paper[1]:.0%} obs, by the {other} means: "
                + (", ".join(shown(*x) for x in reached) + ": met" if reached else "not met")
                + "."
            )
    return "\n".join(lines) + "\n"


def pareto_front(points: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    """
    The points ``(obs_fraction, reward)`` that no other point dominates (:func:`dominates`), by obs.

    :param points: ``(obs_fraction, reward)`` pairs.
    """
    distinct = set(points)
    return sorted(p for p in distinct if not any(dominates(q, p) for q in distinct if q != p))


def run_pareto(
    env: str = "Rooms2x2-v0",
    epsilon: float = 0.25,
    lambdas: Sequence[float] = (0.1, 0.3, 0.5, 1.0, 2.0, 4.0),
    seeds: int = 3,
    workers: int | None = None,
    timesteps: int | None = None,
    low_level: Sequence[str] = ("position",),
    out: str | Path = RESULTS_DIR,
    tensorboard_log: str | None = None,
    log: Callable[[str], None] = print,
) -> Path:
    """
    ``sb3-bonn benchmark pareto``: the paper's Figure "compa". BONN over a sweep of lambda in
    the blind setting and with ``low_level``, R-PG beside; each (setting, lambda) is one point,
    the mean over seeds; the front of each setting is written as CSV and drawn as a PNG, with
    each run's own point faint beside it.

    :param env: the environment id.
    :param epsilon: the action noise.
    :param lambdas: the acquisition costs of the sweep.
    :param seeds: seeds per point.
    :param workers: parallel processes (default: the number of cores).
    :param timesteps: override every run's budget.
    :param low_level: what goes to ``x`` in the second setting (the first is blind).
    :param out: the results folder.
    :param tensorboard_log: one TensorBoard folder for every run.
    :param log: where progress lines go.
    :return: the PNG written.
    """
    if not lambdas:
        raise ValueError("lambdas must be a non-empty list of costs >= 0, got none")
    lambdas = [check_cost(cost) for cost in lambdas]
    if seeds < 1:
        raise ValueError(f"seeds must be >= 1, got {seeds}")
    settings = {"blind": None, "x=" + "+".join(low_level): tuple(low_level)}
    specs = [RunSpec(env, "rpg", s, epsilon=epsilon, timesteps=timesteps) for s in range(seeds)]
    specs += [RunSpec(env, "bonn", s, cost, epsilon, split, timesteps)
              for split in settings.values() for cost in lambdas for s in range(seeds)]  # fmt: skip
    plt = pyplot()  # before the sweep: a missing matplotlib fails now, not after hours of runs
    out = Path(out)
    stem = f"pareto_{env}_eps{epsilon}"
    rows = run_sweep(specs, out / f"{stem}_runs.csv", workers, tensorboard_log, log=log)
    points = _mean_points(rows)
    runs: dict[str, list[tuple[float, float]]] = {}  # each run's own point: a mean can sit where no policy did
    for (split,), rs in group((r for r in rows if r["algo"] == "bonn"), "low_level").items():
        runs[_setting(split)] = [(float(r["obs_fraction"]), float(r["reward_mean"])) for r in rs]
    rpg = [float(r["reward_mean"]) for r in rows if r["algo"] == "rpg"]
    front_csv = io.StringIO()
    writer = csv.writer(front_csv)
    writer.writerow(["setting", "lambda", "obs_fraction", "reward_mean", "on_front"])
    for setting, pts in points.items():
        front = set(pareto_front(pts.values()))
        for cost, (o, r) in sorted(pts.items()):
            writer.writerow([setting, cost, o, r, (o, r) in front])
    if rpg:
        writer.writerow(["rpg", "", 1.0, sum(rpg) / len(rpg), ""])
    limit = current_room_limit(env, epsilon)
    if limit is not None:  # what an agent with y at every step can reach: the ceiling of both fronts
        writer.writerow(["current-room limit", "", 1.0, limit, ""])
    write_text(out / f"{stem}_front.csv", front_csv.getvalue())

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for setting, pts in points.items():
        front = pareto_front(pts.values())
        (line,) = ax.plot([o for o, _ in front], [r for _, r in front], marker="o", label=f"BONN, {setting} (means)")
        colour = line.get_color()
        # The means off the front, hollow; each run's own point, faint.
        ax.plot(
            [o for o, _ in pts.values()], [r for _, r in pts.values()], linestyle="none", marker="o", mfc="none", color=colour
        )
        ax.scatter([o for o, _ in runs[setting]], [r for _, r in runs[setting]], s=12, alpha=0.4, color=colour)
    if rpg:
        ax.axhline(sum(rpg) / len(rpg), color="grey", linestyle="--", label="R-PG (obs = 1)")
    if limit is not None:
        ax.axhline(limit, color="black", linestyle=":", label="current-room limit")
    ax.set_xlabel("obs fraction (acquisitions / steps)")
    ax.set_ylabel("reward")
    ax.set_title(f"{env}, ε = {epsilon}: reward against cost")
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = out / f"{stem}.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    write_text(out / f"{stem}.md", pareto_report(rows, env, epsilon))
    log(f"wrote {out / f'{stem}_runs.csv'}, {out / f'{stem}_front.csv'}, {out / f'{stem}.md'} and {png}")
    return png
