"""Sweeps on Ray Tune: one local Ray shared by the tests of this file, and one cluster started with `ray start`."""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
import ray

from sb3_bonn.benchmarks.runs import RunSpec, read_results, with_settings
from sb3_bonn.benchmarks.sweep import CHECKPOINT_FILE, RAY_SYSTEM_CONFIG, Sweep, SweepInterrupted, run_sweep
from sb3_bonn.benchmarks.table1 import table1_specs
from sb3_bonn.cli import main
from sb3_bonn.common.checkpoint import resume
from sb3_bonn.zoo import build

BIN = Path(sys.executable).parent
# Four runs, no controls: R-PG and RecurrentPPO on both CartPole rows, on a tiny budget.
QUICK = ["benchmark", "table1", "--quick", "--timesteps", "300", "--rows", "CartPole-v0", "--algos", "rpg", "recurrent_ppo"]


@pytest.fixture(scope="module", autouse=True)
def local_ray() -> Iterator[None]:
    """One local Ray of two CPUs for the file's tests: a sweep uses the Ray it finds running."""
    ray.init(address="local", num_cpus=2, include_dashboard=False, _system_config=RAY_SYSTEM_CONFIG)
    yield
    ray.shutdown()


def when(condition: Callable[[], bool], then: Callable[[], None], timeout: float = 300.0) -> threading.Thread:
    """Run ``then`` in a thread as soon as ``condition`` holds (polled every 50 ms)."""

    def watch() -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                then()
                return
            time.sleep(0.05)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_a_quick_table1_sweep_writes_the_csv_and_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [*QUICK, "--out", str(tmp_path), "--tensorboard-log", str(tmp_path / "tb")]
    main(argv)
    out = capsys.readouterr().out
    rows = read_results(tmp_path / "table1_quick.csv")
    assert sorted((r["epsilon"], r["algo"]) for r in rows) == [("0.0", "recurrent_ppo"), ("0.0", "rpg"),
                                                              ("0.25", "recurrent_ppo"), ("0.25", "rpg")]  # fmt: skip
    assert all(int(r["timesteps"]) >= 300 for r in rows)
    report = (tmp_path / "table1_quick.md").read_text()
    assert report.count("| CartPole-v0 |") == 4
    assert "| 200.0 at 100% |" in report  # the paper's R-PG value beside the measured one
    assert "[4/4]" in out
    assert "0 running, 0 failed" in out
    # One TensorBoard folder per run, named by what it is.
    specs = table1_specs([("CartPole-v0", 0.0), ("CartPole-v0", 0.25)], seeds=1, timesteps=300, algos=["rpg", "recurrent_ppo"])
    assert sorted(p.name for p in (tmp_path / "tb").iterdir()) == sorted(f"{s.run_name}_1" for s in specs)
    # Started again, the sweep finds every run done and trains nothing.
    before = (tmp_path / "table1_quick.csv").read_bytes()
    main(argv)
    assert (tmp_path / "table1_quick.csv").read_bytes() == before
    assert "4 of 4 runs already" in capsys.readouterr().out


def trial_folders(results: Path) -> list[Path]:
    return [p for p in results.with_name(f"{results.stem}.ray").glob("*/*") if p.is_dir()]


def test_a_killed_trial_resumes_from_its_checkpoint_and_ends_as_the_unbroken_run(tmp_path: Path) -> None:
    spec = RunSpec("CartPole-v1", "rpg", 3, epsilon=0.25, timesteps=6_000)
    unbroken, n = build(**spec.model_kwargs())
    unbroken.learn(n)
    results = tmp_path / "runs.csv"
    killed: list[int] = []

    def checkpointed_pid() -> int | None:
        for folder in trial_folders(results):
            lines = (folder / "result.json").read_text().splitlines() if (folder / "result.json").exists() else []
            reports = [json.loads(line) for line in lines if line.strip()]
            if any(r.get("checkpointed") for r in reports):
                return reports[-1]["pid"]
        return None

    def kill() -> None:
        pid = checkpointed_pid()
        assert pid is not None
        os.kill(pid, signal.SIGKILL)  # the trial's worker process, mid-run
        killed.append(pid)

    watcher = when(lambda: checkpointed_pid() is not None, kill)
    logs: list[str] = []
    # A checkpoint at every update, handed to Ray; one retry.
    (row,) = run_sweep([spec], results, log=logs.append, checkpoint_every=1e-9, max_failures=1)
    watcher.join(timeout=1)
    assert killed, "the trial ended before it could be killed"
    assert any(line.startswith("RETRY CartPole-v1 eps=0.25 rpg") for line in logs)
    assert int(row["timesteps"]) == unbroken.num_timesteps
    # The run's last checkpoint, the state it ended with, holds the unbroken run's parameters.
    (final,) = [p for folder in trial_folders(results) for p in folder.glob(f"checkpoint_*/{CHECKPOINT_FILE}")]
    fresh, _ = build(**spec.model_kwargs())
    resumed, _ = resume(fresh, final)
    assert resumed.num_timesteps == unbroken.num_timesteps
    for theirs, ours in zip(unbroken.policy.parameters(), resumed.policy.parameters(), strict=True):
        np.testing.assert_array_equal(theirs.detach().numpy(), ours.detach().numpy())


def test_a_stopped_sweep_started_again_trains_only_the_runs_left(tmp_path: Path) -> None:
    results = tmp_path / "runs.csv"
    specs = [RunSpec("CartPole-v1", "rpg", seed, timesteps=3_000) for seed in range(4)]

    def lines() -> int:
        return len(results.read_text().splitlines()) - 1 if results.exists() else 0

    # Stopped as Ctrl+C stops it (Ray Tune takes SIGUSR1 as it takes SIGINT) once two runs are written.
    when(lambda: lines() >= 2, lambda: os.kill(os.getpid(), signal.SIGUSR1))
    first: list[str] = []
    with pytest.raises(SweepInterrupted, match="runs not finished"):
        run_sweep(specs, results, log=first.append)
    written = read_results(results)
    # Two trials run at once, so the one beside the second may end before the stop reaches it.
    done = len(written)
    assert done in (2, 3)
    again: list[str] = []
    rows = run_sweep(specs, results, log=again.append)
    assert again[0].startswith(f"{done} of 4 runs already")
    assert any(line.startswith("resuming Ray's experiment") for line in again)
    trained = [line for line in again if line.startswith("[")]
    assert [line.split("]")[0] for line in trained] == [f"[{n}/4" for n in range(done + 1, 5)]
    assert sorted(int(r["seed"]) for r in rows) == [0, 1, 2, 3]
    assert read_results(results)[:done] == written  # the rows written first untouched


def test_a_trial_with_a_bad_hyperparameter_fails_and_the_others_finish(tmp_path: Path) -> None:
    # An entropy coefficient that is not a number builds, and breaks PPO's first update.
    (tmp_path / "recurrent_ppo.yml").write_text("CartPole-v1:\n  n_steps: 32\n  batch_size: 32\n  ent_coef: 'much'\n")
    (tmp_path / "rpg.yml").write_text("CartPole-v1:\n  n_episodes: 4\n")
    results = tmp_path / "runs.csv"
    specs = [RunSpec("CartPole-v1", "recurrent_ppo", 0, timesteps=200), RunSpec("CartPole-v1", "rpg", 0, timesteps=200),
             RunSpec("CartPole-v1", "rpg", 1, timesteps=200)]  # fmt: skip
    logs: list[str] = []
    with pytest.raises(RuntimeError, match="1 of 3 runs failed") as failure:
        run_sweep(specs, results, hyperparams=str(tmp_path), log=logs.append, max_failures=1)
    assert '"algo":"recurrent_ppo"' in str(failure.value)
    assert any(line.startswith("RETRY CartPole-v1 eps=0.0 recurrent_ppo") for line in logs)  # retried once
    assert any(line.startswith("FAILED CartPole-v1 eps=0.0 recurrent_ppo") and "1 failed" in line for line in logs)
    assert sorted(r["algo"] + r["seed"] for r in read_results(results)) == ["rpg0", "rpg1"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster() -> Iterator[str]:
    """A Ray cluster of one node on 127.0.0.1, started as a user starts one, stopped after the test."""
    port = free_port()
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's socket paths must fit
    ports = {flag: str(free_port()) for flag in ("--dashboard-agent-listen-port", "--dashboard-agent-grpc-port",
                                                 "--metrics-export-port", "--runtime-env-agent-port")}  # fmt: skip
    head = subprocess.Popen(
        [str(BIN / "ray"), "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
         "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats", "--temp-dir", temp,
         "--system-config", json.dumps(RAY_SYSTEM_CONFIG),
         *(x for item in ports.items() for x in item)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                if head.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("the Ray head did not start") from None
                time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # the head and every process it started, in its own session
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(head.pid, signal.SIGKILL)
            head.wait()


def test_the_same_sweep_on_a_cluster_and_a_second_sweep_refused(tmp_path: Path, cluster: str) -> None:
    command = [str(BIN / "sb3-bonn"), *QUICK, "--out", str(tmp_path), "--address", cluster]
    first = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lock = tmp_path / "table1_quick.csv.lock"
        deadline = time.monotonic() + 120
        while not (lock.exists() and lock.read_text()) and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        # A second sweep on the same results while the first runs: refused, and nothing of it written.
        refused = r"table1_quick.csv is being written by another sweep \(pid \d+"
        with pytest.raises(RuntimeError, match=refused), Sweep(tmp_path / "table1_quick.csv"):
            pass
        out, _ = first.communicate(timeout=400)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, out
    assert "4 of 4" not in out
    assert "[4/4]" in out
    rows = read_results(tmp_path / "table1_quick.csv")
    assert len(rows) == 4
    assert len({r["key"] for r in rows}) == 4
    assert "| CartPole-v0 | 0.25 | rpg |" in (tmp_path / "table1_quick.md").read_text()


def test_a_sweep_of_runs_under_other_settings_trains_them_again(tmp_path: Path) -> None:
    hyperparams = tmp_path / "rpg.yml"
    hyperparams.write_text("CartPole-v1:\n  n_episodes: 4\n  learning_rate: 0.01\n")
    spec = RunSpec("CartPole-v1", "rpg", 0, timesteps=200)
    run_sweep([spec], tmp_path / "runs.csv", hyperparams=str(hyperparams), log=lambda _: None)
    hyperparams.write_text("CartPole-v1:\n  n_episodes: 4\n  learning_rate: 0.02\n")
    logs: list[str] = []
    run_sweep([spec], tmp_path / "runs.csv", hyperparams=str(hyperparams), log=logs.append)
    assert logs[0].startswith("0 of 1 runs already")
    keys = [r["key"] for r in read_results(tmp_path / "runs.csv")]
    assert len(keys) == 2
    assert keys[1] == with_settings(spec, str(hyperparams)).key != keys[0]


def test_a_pareto_sweep_over_targets_writes_rows_with_the_target_and_reports_by_target(tmp_path: Path) -> None:
    main(["benchmark", "pareto", "--env", "CartPole-v0", "--epsilon", "0", "--low-level", "0", "2", "--targets", "0.05", "1",
          "--timesteps", "2000", "--seeds", "1", "--out", str(tmp_path)])  # fmt: skip
    stem = tmp_path / "pareto_CartPole-v0_eps0.0_targets"
    rows = read_results(f"{stem}_runs.csv")
    assert sorted((r["algo"], r["low_level"], r["target_obs_rate"]) for r in rows) == [
        ("bonn", "", "0.05"), ("bonn", "", "1.0"), ("bonn", "0 2", "0.05"), ("bonn", "0 2", "1.0"), ("rpg", "", "")
    ]  # fmt: skip
    for r in rows:
        target = float(r["target_obs_rate"]) if r["target_obs_rate"] else None
        assert (json.loads(r["key"]).get("target_obs_rate"), r["lambda"]) == (target, "")
        if r["algo"] == "bonn":
            # The multiplier starts at the file's lambda 0.5 and moves by ki (0.005) x (rate - target) a batch: up
            # while an untrained gate acquires more than 5% of the steps, down while it acquires less than all.
            assert (float(r["final_lambda"]) > 0.5) == (r["target_obs_rate"] == "0.05")
        else:
            assert r["final_lambda"] == ""
    report = Path(f"{stem}.md").read_text().splitlines()
    assert report.count("| target | blind | x=0+2 |") == 2  # the points, then whether each held its target
    assert [line.split(" | ")[0] for line in report if line.startswith(("| 0.05 ", "| 1 "))] == ["| 0.05", "| 1"] * 2
    assert sum(line.startswith(("| 0.05 | obs ", "| 1 | obs ")) and "λ at the end" in line for line in report) == 2
    with Path(f"{stem}_front.csv").open() as f:
        assert next(f).strip() == "setting,target_obs_rate,obs_fraction,reward_mean,on_front"
    assert Path(f"{stem}.png").stat().st_size > 0
