"""The runs of a sweep: what a run is, how it trains and evaluates, and its line of the results file."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import heapq
import io
import json
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from sb3_bonn.common.output import write_text
from sb3_bonn.zoo import build, load_hyperparams, make_env_source, target_overrides

FIELDS = [
    "key", "env", "epsilon", "algo", "lambda", "low_level", "seed", "reward_mean", "reward_std", "obs_fraction",
    "det_reward_mean", "det_obs_fraction", "timesteps", "wall_s", "machine", "target_obs_rate", "final_lambda",
]  # fmt: skip
# The columns of the files written before target rates: they read with those two columns empty.
EARLIER_FIELDS = FIELDS[: FIELDS.index("target_obs_rate")]
# Fields of a run that came after results files were written: left out of the key at their default,
# so that the runs of those files keep their keys.
LATER_SPEC_FIELDS = ("target_obs_rate",)
EVAL_EPISODES = 100  # the authors' protocol
RESULTS_DIR = Path(__file__).resolve().parents[2] / "benchmarks" / "results"
CHECKPOINT_EVERY = 600.0  # seconds between two checkpoints of a run (:func:`execute`)
PROGRESS_EVERY = 15.0  # seconds between two progress lines of a run (:func:`execute`)


@dataclass(frozen=True)
class RunSpec:
    """
    One training run of a sweep.

    :param env: environment id.
    :param algo: ``"bonn"``, ``"rpg"``, ``"recurrent_ppo"`` or ``"ppo"``.
    :param seed: the seed.
    :param acquisition_cost: lambda (BONN).
    :param epsilon: action noise.
    :param low_level: what goes to ``x`` (BONN; ``None``: blind).
    :param timesteps: training steps (``None``: the hyperparameter file's).
    :param gate: BONN's acquisition gate: ``"learned"``, or a control, ``"coin"`` or ``"periodic"``.
    :param gate_rate: the acquisition rate of a control gate.
    :param settings: a fingerprint of the hyperparameters the run trains with (:func:`with_settings`;
        a sweep fills it in), so that a changed hyperparameter file does not match older runs.
    :param target_obs_rate: BONN's target acquisition rate (lambda then the Lagrange multiplier,
        starting at ``acquisition_cost`` or the file's, the file's warm-up of lambda dropped:
        :func:`~sb3_bonn.zoo.target_overrides`; ``None``: lambda fixed).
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
    target_obs_rate: float | None = None

    @property
    def key(self) -> str:
        """A stable name of the run: what a restarted sweep matches finished lines by."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        fields = {k: v for k, v in asdict(self).items() if k not in LATER_SPEC_FIELDS or v != defaults[k]}
        return json.dumps(fields, sort_keys=True, separators=(",", ":"))

    def model_kwargs(self) -> dict[str, Any]:
        """The keywords of :func:`sb3_bonn.zoo.build` and :func:`~sb3_bonn.zoo.train` for this run."""
        gate = {"policy_kwargs": {"gate": self.gate, "gate_rate": self.gate_rate}} if self.gate != "learned" else None
        return {
            "algo": self.algo, "env_id": self.env, "timesteps": self.timesteps, "seed": self.seed,
            "acquisition_cost": self.acquisition_cost, "epsilon": self.epsilon,
            "overrides": target_overrides(self.target_obs_rate, gate),
            "low_level": list(self.low_level) if self.low_level is not None else None,
        }  # fmt: skip

    @classmethod
    def from_key(cls, key: str) -> RunSpec:
        """
        The run of a :attr:`key`.

        :param key: the run's key, from a results file or a trial's config.
        """
        fields = json.loads(key)
        if fields["low_level"] is not None:
            fields["low_level"] = tuple(fields["low_level"])  # JSON gives a list: specs must hash
        return cls(**fields)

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
        if self.target_obs_rate is not None:
            parts.append(f"target{self.target_obs_rate:g}")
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
    checkpoint_every: float = CHECKPOINT_EVERY,
    on_save: Callable[[Path], None] | None = None,
) -> dict[str, Any]:
    """
    Train and evaluate one run (in a worker process, one torch thread) and return its CSV row.
    A BONN or R-PG run writes a progress line to standard output every ``PROGRESS_EVERY``
    seconds (:class:`~sb3_bonn.common.callbacks.ProgressLine`: steps, reward, obs and the time
    left at the run's own rate), which Ray passes on to the sweep's output.

    With ``checkpoint``, a BONN or R-PG run saves itself there between two updates every
    ``checkpoint_every`` seconds and once more when its training ends, and, if the file is there
    when it starts, goes on from it as if it had never stopped (:mod:`sb3_bonn.common.checkpoint`);
    its wall time is then the training time of the parts that made the model. A RecurrentPPO run,
    whose rollouts carry episodes from one update to the next, always trains from the start.

    :param spec: the run.
    :param tensorboard_log: the TensorBoard folder.
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :param checkpoint: the run's checkpoint file.
    :param checkpoint_every: seconds of training between two checkpoints.
    :param on_save: called with the checkpoint file after each save.
    """
    import torch as th

    from sb3_bonn.common.callbacks import ProgressLine
    from sb3_bonn.common.checkpoint import learn_resumable, save_checkpoint
    from sb3_bonn.common.episodic import EpisodicPolicyGradient
    from sb3_bonn.common.evaluation import evaluate, evaluation_seed

    th.set_num_threads(1)
    # Deprecations (CartPole-v0 is out of date) would repeat in every worker; a run's own
    # warnings, such as hyperparameters missing for its environment, stay.
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    start = time.perf_counter()
    model, n_timesteps = build(**spec.model_kwargs(), tensorboard_log=tensorboard_log, hyperparams=hyperparams)
    before = 0.0
    progress = ProgressLine(spec.run_name, every=PROGRESS_EVERY) if isinstance(model, EpisodicPolicyGradient) else None
    if checkpoint is not None and isinstance(model, EpisodicPolicyGradient):
        model, before = learn_resumable(
            model, n_timesteps, checkpoint, checkpoint_every, tb_log_name=spec.run_name, on_save=on_save,
            callback=progress,
        )  # fmt: skip
        # The trained run's state as its last checkpoint: a stop during the evaluation trains nothing again.
        save_checkpoint(model, Path(checkpoint), before + time.perf_counter() - start)
        if on_save is not None:
            on_save(Path(checkpoint))
    else:
        model.learn(n_timesteps, tb_log_name=spec.run_name, callback=progress)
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
        "target_obs_rate": spec.target_obs_rate if spec.target_obs_rate is not None else "",
        # Where the multiplier of a target rate ended (BONN.lagrangian): the price the rate costs.
        "final_lambda": lagrangian.value if (lagrangian := getattr(model, "lagrangian", None)) is not None else "",
    }


def read_results(path: str | Path) -> list[dict[str, str]]:
    """
    The finished runs of a results file. Each run is one line (no field holds a newline), read
    on its own, so that a line cut short by a stopped sweep is dropped without touching the next.
    A file written before target rates (:data:`EARLIER_FIELDS`) reads with the later columns empty.

    :param path: the results CSV (no file: no runs).
    """
    path = Path(path)
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    if not lines:
        return []
    header = next(csv.reader(lines[:1]))
    if header not in (FIELDS, EARLIER_FIELDS):
        raise ValueError(f"{path} is not a results file of this version (columns {header}): move it away")
    rows = []
    for line in lines[1:]:
        try:
            values = next(csv.reader([line]), [])
        except csv.Error:
            continue
        row = dict.fromkeys(FIELDS, "") | dict(zip(header, values, strict=False))
        if len(values) == len(header) and row["key"].startswith("{") and row["key"].endswith("}") and row["wall_s"]:
            rows.append(row)
    return rows


def append_row(path: Path, row: dict[str, Any]) -> None:
    """
    Append one finished run, whole, and flush it to disk before anything else happens.

    :param path: the results CSV (made, with its header, if it is not there).
    :param row: the run's values of :data:`FIELDS`.
    """
    new = not path.exists() or path.stat().st_size == 0
    if not new and next(csv.reader([_first_line(path)]), []) == EARLIER_FIELDS:
        _upgrade(path)
    with path.open("a", newline="") as f:
        if not new and not _ends_with_newline(path):
            f.write("\n")  # a line cut short by a stop is closed off, so the next one stays whole
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        if new:
            writer.writeheader()
        writer.writerow(row)
        f.flush()
        os.fsync(f.fileno())


def _first_line(path: Path) -> str:
    with path.open(newline="") as f:
        return f.readline().rstrip("\r\n")


def _upgrade(path: Path) -> None:
    """A file of :data:`EARLIER_FIELDS` rewritten whole with :data:`FIELDS`, its runs' later columns empty."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=FIELDS)
    writer.writeheader()
    writer.writerows(read_results(path))
    write_text(path, text.getvalue())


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


def run_kind(key: str) -> str:
    """
    A run's key without its seed and its control gate's rate (each control seed has its own):
    the seeds of one setting, whose wall times are alike.

    :param key: :attr:`RunSpec.key`.
    """
    return json.dumps({k: v for k, v in json.loads(key).items() if k not in ("seed", "gate_rate")}, sort_keys=True)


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


def mean_std(values: Sequence[float]) -> str:
    """
    ``mean ± std`` of ``values`` as the reports print it (``-`` for none).

    :param values: the numbers, one a run.
    """
    if not values:
        return "-"
    mean = sum(values) / len(values)
    std = (sum((v - mean) ** 2 for v in values) / len(values)) ** 0.5
    return f"{mean:.4g} ± {std:.2g}"
