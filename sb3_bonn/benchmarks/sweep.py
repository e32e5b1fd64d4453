"""
Sweeps on Ray Tune: every run of a sweep is one trial of one CPU and one torch thread, on a local
Ray started for the sweep or on a running Ray cluster.

Ray schedules the trials, retries a failed one (``max_failures``), keeps the experiment's state
and resumes it: a sweep started again with the same runs restores its experiment
(``Tuner.restore``) and trains only the trials not finished, each interrupted trial from the last
checkpoint its run handed to Ray (:mod:`sb3_bonn.common.checkpoint`, the exact state between two
updates). The results CSV, one line a run, is written from the trials' results as they end.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import ray
from ray import tune
from ray.tune.experiment import Trial

from sb3_bonn.benchmarks.runs import (
    CHECKPOINT_EVERY,
    FIELDS,
    RunSpec,
    append_row,
    check_specs,
    execute,
    machine_description,
    read_results,
    run_kind,
    time_left,
    with_settings,
)

MAX_FAILURES = 1  # retries of a failed trial (a lost worker, a killed process) before it is reported
CONNECT_TIMEOUT = 10.0  # seconds to reach a cluster's address before giving up
CHECKPOINT_FILE = "run.pkl"
# Ray gives a worker process 60 s to start; on a machine busy with other work, importing torch
# in a new process has taken longer, and the trial failed without a run.
RAY_SYSTEM_CONFIG = {"worker_register_timeout_seconds": 600}


def run_trial(config: dict[str, Any]) -> None:
    """
    The Ray Tune trainable of one run: :func:`~sb3_bonn.benchmarks.runs.execute`, handing each
    checkpoint of the run to Ray (:func:`report_checkpoint`) and going on from the trial's last
    one when Ray restarts it, then reporting the run's CSV row.

    :param config: the trial's ``key`` (:attr:`RunSpec.key`), ``tensorboard_log``, ``hyperparams``
        and ``checkpoint_every``.
    """
    spec = RunSpec.from_key(config["key"])
    with tempfile.TemporaryDirectory() as folder:
        last = tune.get_checkpoint()
        if last is not None:
            last.to_directory(folder)
        row = execute(
            spec, config["tensorboard_log"], config["hyperparams"], Path(folder) / CHECKPOINT_FILE,
            config["checkpoint_every"], report_checkpoint,
        )  # fmt: skip
    tune.report(row)


def report_checkpoint(path: Path) -> None:
    """
    Hand a run's checkpoint file to Ray Tune, which keeps it with the trial's state (a copy: the
    run goes on writing its own).

    :param path: the checkpoint file (:func:`~sb3_bonn.common.checkpoint.save_checkpoint`).
    """
    with tempfile.TemporaryDirectory() as folder:
        shutil.copy2(path, Path(folder) / CHECKPOINT_FILE)
        tune.report({"checkpointed": True}, checkpoint=tune.Checkpoint.from_directory(folder))


class SweepInterrupted(RuntimeError):
    """A sweep stopped before its runs ended (Ctrl+C): the same command goes on from Ray's state."""


def _trial_name(trial: Trial) -> str:
    return RunSpec.from_key(trial.config["key"]).run_name


def _trial_dirname(trial: Trial) -> str:
    return hashlib.sha256(trial.config["key"].encode()).hexdigest()[:16]


def _describe(spec: RunSpec) -> str:
    target = f" target={spec.target_obs_rate}" if spec.target_obs_rate is not None else ""
    return f"{spec.env} eps={spec.epsilon} {spec.label} lambda={spec.acquisition_cost}{target} seed={spec.seed}"


# Ray pickles a sweep's callbacks with its experiment; a restored sweep must report through its
# own progress display, not through a copy of the first one's (:meth:`Progress.__reduce__`).
_LIVE: dict[str, Progress] = {}


def _live_progress(token: str) -> Progress:
    return _LIVE[token]


class Progress(tune.Callback):
    """
    The progress display of a sweep and the writer of its results: each trial that ends appends
    its row to the CSV at once, and a line gives the runs done, running and failed and the time
    left (:func:`~sb3_bonn.benchmarks.runs.time_left`), each run to go expected to take the mean
    wall time of the finished runs of its kind (:func:`~sb3_bonn.benchmarks.runs.run_kind`),
    those of this machine first.

    :param token: the experiment's path, under which the sweep finds this display again on restore.
    :param results: the results CSV.
    :param total: the runs of the sweep, those already in the file counted.
    :param rows: the rows already in the file.
    :param cpus: the CPUs the trials share.
    :param log: where the lines go.
    """

    def __init__(
        self, token: str, results: Path, total: int, rows: Sequence[dict[str, str]], cpus: int, log: Callable[[str], None]
    ) -> None:
        self.token, self.results, self.total, self.cpus, self.log = token, results, total, cpus, log
        self.written = {r["key"] for r in rows}
        self.failed: list[str] = []
        self.began: dict[str, float] = {}
        self.start = time.perf_counter()
        # Walls compare only on one machine: another machine's runs count only for a kind with none here.
        here = machine_description()
        self.walls: dict[str, list[float]] = {}
        self.elsewhere: dict[str, list[float]] = {}
        for r in rows:
            (self.walls if r["machine"] == here else self.elsewhere).setdefault(run_kind(r["key"]), []).append(
                float(r["wall_s"])
            )

    def __reduce__(self) -> tuple[Callable[[str], Progress], tuple[str]]:
        return _live_progress, (self.token,)

    def expected(self, key: str) -> float | None:
        """
        The expected wall time of the run ``key``: its kind's mean, ``None`` for a kind with no
        finished run (another kind's wall says nothing of it: the run's own line gives its time left).

        :param key: the run's key.
        """
        known = self.walls.get(run_kind(key)) or self.elsewhere.get(run_kind(key))
        return sum(known) / len(known) if known else None

    def status(self, trials: Sequence[Trial], ended: Trial) -> str:
        """
        Runs done, running and failed, and the time left.

        :param trials: the sweep's trials.
        :param ended: the trial that just ended.
        """
        now = time.perf_counter()
        going = [t for t in trials if t.status == Trial.RUNNING and t is not ended]
        queued = [t for t in trials if t.status == Trial.PENDING and t is not ended]
        head = f"{len(going)} running, {len(self.failed)} failed; {now - self.start:.0f} s elapsed"
        expected_going = [self.expected(t.config["key"]) for t in going]
        expected_queued = [self.expected(t.config["key"]) for t in queued]
        if None in expected_going or None in expected_queued:
            return head + ", the time left in the runs' own lines"
        left = time_left(
            [(e, now - self.began.get(t.trial_id, now)) for e, t in zip(expected_going, going, strict=True)],
            expected_queued,  # type: ignore[arg-type]
            self.cpus,
        )
        return head + f", ~{left:.0f} s left"

    def on_trial_start(self, iteration: int, trials: list[Trial], trial: Trial, **info: Any) -> None:
        self.began[trial.trial_id] = time.perf_counter()

    def on_trial_complete(self, iteration: int, trials: list[Trial], trial: Trial, **info: Any) -> None:
        result = trial.last_result
        if not all(k in result for k in FIELDS):
            return  # stopped before its end (an interrupted sweep): it goes on when restored
        row = {k: result[k] for k in FIELDS}
        if row["key"] not in self.written:
            append_row(self.results, row)
            self.written.add(row["key"])
        self.walls.setdefault(run_kind(row["key"]), []).append(float(row["wall_s"]))
        spec = RunSpec.from_key(row["key"])
        self.log(
            f"[{len(self.written)}/{self.total}] {_describe(spec)}: reward {row['reward_mean']:.1f}, "
            f"obs {row['obs_fraction']:.3f} ({row['wall_s']:.0f} s); {self.status(trials, trial)}"
        )

    def on_trial_recover(self, iteration: int, trials: list[Trial], trial: Trial, **info: Any) -> None:
        self.log(f"RETRY {_describe(RunSpec.from_key(trial.config['key']))}: {_error(trial)}")

    def on_trial_error(self, iteration: int, trials: list[Trial], trial: Trial, **info: Any) -> None:
        self.failed.append(f"{trial.config['key']}: {_error(trial)}")
        self.log(f"FAILED {_describe(RunSpec.from_key(trial.config['key']))}: {_error(trial)}; {self.status(trials, trial)}")


def _error(trial: Trial) -> str:
    """The last line of a trial's error: the exception raised in the run, or the loss of its worker."""
    error = trial.get_pickled_error() or trial.get_error()
    text = str(error).strip().splitlines()
    return text[-1] if text else repr(error)


def check_reachable(address: str, timeout: float = CONNECT_TIMEOUT) -> None:
    """
    Fail fast on a cluster address nobody answers at: Ray itself would retry for minutes.

    :param address: ``HOST:PORT`` of the head (another form, such as ``auto``, is left to Ray).
    :param timeout: seconds to wait for the head to answer.
    :raises ConnectionError: naming the address.
    """
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit() or "//" in host:
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError as error:
        raise ConnectionError(
            f"no Ray cluster answers at {address} ({error}): start one with `ray start --head` there, "
            "or leave out --address (and RAY_ADDRESS) for a local Ray"
        ) from None


@contextmanager
def ray_running(address: str | None = None, workers: int | None = None) -> Iterator[int]:
    """
    Ray for a sweep: the one this process is connected to already; else the cluster at
    ``address`` (or ``RAY_ADDRESS``); else a local Ray of ``workers`` CPUs, started here and
    stopped at the end.

    :param address: a running cluster's ``HOST:PORT``.
    :param workers: the CPUs of a local Ray (default: the number of cores).
    :return: the CPUs the trials share.
    """
    started = not ray.is_initialized()
    if started:
        address = address or os.environ.get("RAY_ADDRESS")
        if address:
            check_reachable(address)
            ray.init(address=address, include_dashboard=False, configure_logging=False)
        else:
            ray.init(address="local", num_cpus=workers or os.cpu_count() or 1, include_dashboard=False,
                     _system_config=RAY_SYSTEM_CONFIG)  # fmt: skip
    try:
        yield int(ray.cluster_resources().get("CPU", 1))
    finally:
        if started:
            ray.shutdown()


_HELD: set[Path] = set()  # the results files this process holds the lock of (a sweep of several steps)


@contextmanager
def results_lock(results: Path) -> Iterator[None]:
    """
    Hold ``<results>.lock`` while a sweep writes ``results``: a second sweep on the same file is
    refused, and the first goes on unharmed.

    :param results: the results CSV.
    :raises RuntimeError: if another sweep holds the lock, naming it.
    """
    results = results.resolve()
    if results in _HELD:
        yield
        return
    lock = results.with_name(results.name + ".lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with lock.open("a+") as f:
        _flock(f, results)
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} on {socket.gethostname()}, since {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
        f.flush()
        _HELD.add(results)
        try:
            yield
        finally:
            _HELD.discard(results)
            fcntl.flock(f, fcntl.LOCK_UN)


def _flock(f: IO[str], results: Path) -> None:
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.seek(0)
        holder = f.read().strip() or "another process"
        raise RuntimeError(
            f"{results} is being written by another sweep ({holder}): wait for it to end, or use another --out"
        ) from None


class Sweep:
    """
    A sweep's Ray and its results file, for one or more batches of runs (:meth:`run`): Table 1
    runs its controls after its learned runs on the same Ray, under one lock.

    :param results: the CSV file of finished runs.
    :param workers: the CPUs of a local Ray (default: the number of cores; a cluster has its own).
    :param tensorboard_log: one TensorBoard folder for every run (one sub-folder a run).
    :param hyperparams: a hyperparameter file or folder (default: ``benchmarks/hyperparams``).
    :param log: where progress lines go.
    :param address: a running Ray cluster's ``HOST:PORT`` (default: ``RAY_ADDRESS``, else a local Ray).
    :param max_failures: retries of a failed trial before it is reported.
    :param checkpoint_every: seconds of training between two checkpoints of a run.
    """

    def __init__(
        self,
        results: str | Path,
        workers: int | None = None,
        tensorboard_log: str | None = None,
        hyperparams: str | None = None,
        log: Callable[[str], None] = print,
        address: str | None = None,
        max_failures: int = MAX_FAILURES,
        checkpoint_every: float = CHECKPOINT_EVERY,
    ) -> None:
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if max_failures < 0:
            raise ValueError(f"max_failures must be >= 0, got {max_failures}")
        if checkpoint_every <= 0:
            raise ValueError(f"checkpoint_every must be > 0 seconds, got {checkpoint_every}")
        # Ray's trials run in their own folders: every path they are given is absolute.
        self.results = Path(results).absolute()
        self.tensorboard_log = str(Path(tensorboard_log).absolute()) if tensorboard_log else None
        self.hyperparams = str(Path(hyperparams).absolute()) if hyperparams else None
        self.workers, self.log, self.address = workers, log, address
        self.max_failures, self.checkpoint_every = max_failures, checkpoint_every
        self.cpus = 0
        self._stack: list[Any] = []
        self._checked: set[RunSpec] = set()

    def check(self, specs: Sequence[RunSpec]) -> None:
        """
        Build (without training) one model of every setting among ``specs`` not built yet
        (:func:`~sb3_bonn.benchmarks.runs.check_specs`): called before the sweep starts Ray, a bad
        setting fails at once.

        :param specs: the runs.
        """
        settings = [s for s in dict.fromkeys(dataclasses.replace(s, seed=0, settings=None) for s in specs)
                    if s not in self._checked]  # fmt: skip
        check_specs(settings, self.hyperparams)
        self._checked.update(settings)

    def __enter__(self) -> Sweep:
        read_results(self.results)  # a file of another version is refused before Ray starts
        ray_context = ray_running(self.address, self.workers)
        self.cpus = ray_context.__enter__()
        self._stack.append(ray_context)
        try:
            lock = results_lock(self.results)
            lock.__enter__()
        except BaseException as error:
            ray_context.__exit__(type(error), error, error.__traceback__)
            self._stack.clear()
            raise
        self._stack.append(lock)
        return self

    def __exit__(self, *exc: Any) -> None:
        while self._stack:
            self._stack.pop().__exit__(*exc)

    def experiment(self, specs: Sequence[RunSpec]) -> Path:
        """
        Where Ray keeps the experiment of ``specs``: ``<results>.ray/<digest of their keys>``.

        :param specs: the sweep's runs.
        """
        digest = hashlib.sha256("\n".join(sorted(s.key for s in specs)).encode()).hexdigest()[:16]
        return self.results.with_name(f"{self.results.stem}.ray") / digest

    def run(self, specs: Sequence[RunSpec]) -> list[dict[str, str]]:
        """
        Train every run of ``specs`` not in the results file under the same hyperparameters
        (:func:`~sb3_bonn.benchmarks.runs.with_settings`: a run trained under other settings of
        the files is trained again), one Ray Tune trial a run; every setting is built once first
        (:func:`~sb3_bonn.benchmarks.runs.check_specs`). If Ray holds an experiment of the same
        runs (a sweep stopped and started again), it is restored: only its unfinished and failed
        trials train, each from its last checkpoint. A failed trial is reported and the others go
        on; the sweep raises at the end, naming the failed runs.

        :param specs: the runs.
        :return: the rows of every spec, from this sweep or an earlier one.
        :raises RuntimeError: after the sweep, if any run failed or did not finish.
        """
        specs = list(dict.fromkeys(with_settings(s, self.hyperparams) for s in specs))
        if not specs:
            return []
        rows = read_results(self.results)
        done = {r["key"] for r in rows}
        todo = [s for s in specs if s.key not in done]
        self.log(f"{len(specs) - len(todo)} of {len(specs)} runs already in {self.results}; "
                 f"{len(todo)} to go on {self.cpus} CPUs")  # fmt: skip
        if todo:
            self.check(todo)
            self._fit(todo, self.experiment(specs), len(specs), rows)
        keys = {s.key for s in specs}
        return [r for r in read_results(self.results) if r["key"] in keys]

    def _fit(self, todo: Sequence[RunSpec], experiment: Path, total: int, rows: list[dict[str, str]]) -> None:
        token = str(experiment)
        progress = _LIVE[token] = Progress(token, self.results, total, rows, self.cpus, self.log)
        trainable = tune.with_resources(run_trial, {"cpu": 1})
        # Every checkpoint of a run is written into the experiment's state at once (so that a stop
        # loses none): the snapshots this takes are wanted, Ray's warning that they are many is not.
        os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
        try:
            if tune.Tuner.can_restore(token):
                self.log(f"resuming Ray's experiment {experiment}")
                tuner = tune.Tuner.restore(token, trainable, resume_unfinished=True, resume_errored=True)
            else:
                keys = tune.grid_search([s.key for s in todo])
                config = {"tensorboard_log": self.tensorboard_log, "hyperparams": self.hyperparams,
                          "checkpoint_every": self.checkpoint_every, "key": keys}  # fmt: skip
                tuner = tune.Tuner(
                    trainable,
                    param_space=config,
                    # One process a worker CPU, reused from run to run: torch is imported once.
                    tune_config=tune.TuneConfig(
                        reuse_actors=True, trial_name_creator=_trial_name, trial_dirname_creator=_trial_dirname
                    ),
                    run_config=tune.RunConfig(
                        name=experiment.name,
                        storage_path=str(experiment.parent),
                        failure_config=tune.FailureConfig(max_failures=self.max_failures),
                        checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                        callbacks=[progress],
                        verbose=0,
                    ),
                )
            grid = tuner.fit()
        finally:
            _LIVE.pop(token, None)
        # Every finished trial's row, also of one whose line a stopped sweep had not written yet.
        unfinished = 0
        for result in grid:
            metrics = result.metrics or {}
            if result.error is None and all(k in metrics for k in FIELDS):
                if metrics["key"] not in progress.written:
                    append_row(self.results, {k: metrics[k] for k in FIELDS})
                    progress.written.add(metrics["key"])
            elif result.error is None:
                unfinished += 1
        failed = progress.failed or [f"{r.config['key']}: {r.error}" for r in grid if r.error is not None]
        where = f"the finished ones are in {self.results}; the same command goes on with the others"
        if unfinished:
            raise SweepInterrupted(f"stopped with {unfinished} of {len(todo)} runs not finished ({where})")
        if failed:
            raise RuntimeError(f"{len(failed)} of {len(todo)} runs failed ({where}):\n" + "\n".join(failed))


def run_sweep(specs: Sequence[RunSpec], results: str | Path, **kwargs: Any) -> list[dict[str, str]]:
    """
    One batch of runs on its own Ray (:meth:`Sweep.run`).

    :param specs: the runs.
    :param results: the CSV file of finished runs.
    :param kwargs: the keywords of :class:`Sweep`.
    :return: the rows of every spec, from this sweep or an earlier one.
    """
    sweep = Sweep(results, **kwargs)
    sweep.check(specs)
    with sweep:
        return sweep.run(specs)
