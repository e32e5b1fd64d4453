import csv
import dataclasses
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sb3_bonn.benchmarks.pareto import pareto_front, pareto_report, run_pareto, undominated
from sb3_bonn.benchmarks.runs import (
    EARLIER_FIELDS,
    FIELDS,
    RunSpec,
    append_row,
    check_specs,
    machine_description,
    read_results,
    run_kind,
    time_left,
    with_settings,
)
from sb3_bonn.benchmarks.sweep import Progress, run_sweep
from sb3_bonn.benchmarks.table1 import (
    control_specs,
    current_room_limit,
    table1_report,
    table1_rows,
    table1_specs,
    table1_verdict,
)
from sb3_bonn.cli import main


def test_table1_rows_and_specs() -> None:
    assert len(table1_rows()) == 6
    assert table1_rows(["Rooms3x3-v0"]) == [("Rooms3x3-v0", 0.0), ("Rooms3x3-v0", 0.25)]
    with pytest.raises(ValueError, match="not a row of Table 1"):
        table1_rows(["Pong-v5"])
    specs = table1_specs([("LunarLander-v3", 0.0)], seeds=2)
    assert sorted({(s.algo, s.acquisition_cost) for s in specs}, key=str) == sorted(
        {("rpg", None), ("bonn", 0.5), ("bonn", 5.0), ("recurrent_ppo", None)}, key=str
    )
    assert len(specs) == 8
    only = table1_specs([("LunarLander-v3", 0.0)], seeds=2, algos=["rpg", "bonn"])
    assert sorted(s.algo for s in only) == ["bonn"] * 4 + ["rpg"] * 2
    with pytest.raises(ValueError, match=r"\['ppo'\] not among the algorithms of Table 1"):
        table1_specs([("LunarLander-v3", 0.0)], seeds=2, algos=["rpg", "ppo"])


def test_pareto_front() -> None:
    points = [(0.5, -20.0), (0.2, -25.0), (0.3, -19.0), (0.9, -18.0), (0.4, -30.0)]
    assert pareto_front(points) == [(0.2, -25.0), (0.3, -19.0), (0.9, -18.0)]
    # Ties: a repeated point counts once; as many looks for less reward, or more looks for as much, are beaten.
    assert pareto_front([*points, (0.3, -19.0), (0.3, -22.0), (0.35, -19.0)]) == [(0.2, -25.0), (0.3, -19.0), (0.9, -18.0)]


def test_table1_verdicts_follow_the_targets() -> None:
    # BONN: the paper's reward at no more than its obs (CartPole lambda 0.5: 199.7 at 6%).
    assert table1_verdict("CartPole-v0", 0.0, "bonn", 0.5, 199.7, 0.06) == "yes"
    assert table1_verdict("CartPole-v0", 0.0, "bonn", 0.5, 199.6, 0.05) == "no"
    assert table1_verdict("CartPole-v0", 0.0, "bonn", 0.5, 200.0, 0.061) == "no"
    # R-PG: within 2% (LunarLander 227.3: 222.754 and above; negative rewards by their size).
    assert table1_verdict("LunarLander-v3", 0.0, "rpg", None, 222.8, 1.0) == "yes"
    assert table1_verdict("LunarLander-v3", 0.0, "rpg", None, 222.7, 1.0) == "no"
    # The rooms: within 1.0 of the current-room limit at the row's noise (-4.18 at epsilon 0,
    # -13.36 at 0.25), not of the paper's -3.3 and -14.9 (2% of which would let -15.2 pass).
    assert table1_verdict("Rooms3x3-v0", 0.0, "rpg", None, -5.1, 1.0) == "yes"
    assert table1_verdict("Rooms3x3-v0", 0.0, "rpg", None, -5.3, 1.0) == "no"
    assert table1_verdict("Rooms3x3-v0", 0.25, "rpg", None, -14.3, 1.0) == "yes"
    assert table1_verdict("Rooms3x3-v0", 0.25, "rpg", None, -14.4, 1.0) == "no"
    assert current_room_limit("CartPole-v0", 0.0) is None  # no rooms, no limit: the 2% rule above
    # Controls: below the learned gate's reward on the row; the peer has no target.
    assert table1_verdict("CartPole-v0", 0.0, "bonn-coin", 0.5, 150.0, 0.07, bonn_reward=198.0) == "yes"
    assert table1_verdict("CartPole-v0", 0.0, "bonn-periodic", 0.5, 200.0, 0.07, bonn_reward=198.0) == "no"
    assert table1_verdict("CartPole-v0", 0.0, "recurrent_ppo", None, 200.0, 1.0) == "-"


def test_table1_report_means_over_seeds_and_marks_the_controls() -> None:
    def row(algo: str, cost: str, seed: int, reward: float, obs: float) -> dict[str, str]:
        values = {"env": "CartPole-v0", "epsilon": "0.0", "algo": algo, "lambda": cost, "seed": str(seed),
                  "reward_mean": str(reward), "reward_std": "0", "obs_fraction": str(obs), "det_reward_mean": str(reward),
                  "det_obs_fraction": str(obs), "timesteps": "1000", "wall_s": "10", "machine": "cpu A"}  # fmt: skip
        return {"key": f"{algo}{cost}{seed}", "low_level": "", **values}

    rows = [row("bonn", "0.5", 0, 200.0, 0.05), row("bonn", "0.5", 1, 199.0, 0.07),
            row("bonn-coin", "0.5", 1, 199.2, 0.06), row("bonn-periodic", "0.5", 0, 199.6, 0.06)]  # fmt: skip
    lines = {line.split(" | ")[2]: line for line in table1_report(rows, wall_s=12.0, ran=2).splitlines() if "CartPole" in line}
    # BONN's mean 199.5 at 0.06 is short of 199.7. Each control is judged on its own seed: the coin
    # (seed 1) beats BONN's 199.0 there, the period (seed 0) is under its 200.0, though against the
    # mean over both seeds the verdicts would be the other way round.
    assert "| 2 | 199.5 ± 0.5 | 0.06 ± 0.01 |" in lines["bonn"]
    assert "| 199.7 at 6% | no |" in lines["bonn"]
    assert "| - | no |" in lines["bonn-coin"]
    assert "| 0.06 ± 0 | - | - |" in lines["bonn-coin"]  # its most likely choice never looks: no det. figures
    assert "| 0.06 ± 0 | 199.6 ± 0 | 0.06 ± 0 |" in lines["bonn-periodic"]
    assert "| - | yes |" in lines["bonn-periodic"]
    rows[2]["seed"] = "2"  # a control on a seed BONN has not run: no verdict
    coin = next(line for line in table1_report(rows).splitlines() if "| bonn-coin |" in line)
    assert "| - | - |" in coin
    report = table1_report(rows, wall_s=12.0, ran=2)
    assert "The 4 runs took 40 s of training in all (one core each), on cpu A." in report
    assert "trained 2 of them in 12 s" in report
    # Runs from two machines: each one's share of the time, since wall times compare only on one.
    rows[0]["machine"] = "cpu B"
    assert "took 40 s of training in all (one core each), 3 on cpu A (30 s), 1 on cpu B (10 s)." in table1_report(rows)


def finished_row(spec: RunSpec, wall: float, machine: str) -> dict:
    """The line of a finished run, its numbers made up."""
    row = dict.fromkeys(FIELDS, "0")
    row.update(key=spec.key, env=spec.env, epsilon=spec.epsilon, algo=spec.label, seed=spec.seed, low_level="",
               reward_mean=1.0, obs_fraction=1.0, wall_s=wall, machine=machine, **{"lambda": ""})  # fmt: skip
    return row


def test_a_run_is_expected_to_take_what_its_kind_took_on_this_machine_first(tmp_path: Path) -> None:
    def spec(algo: str, seed: int) -> RunSpec:
        return with_settings(RunSpec("CartPole-v0", algo, seed, 0.5 if algo == "bonn" else None, timesteps=200))

    here = machine_description()
    # BONN runs from this machine (10,000 s) and from a faster one (100 s); R-PG only from the other.
    rows = [finished_row(spec("bonn", 0), 10_000.0, here), finished_row(spec("bonn", 1), 100.0, "cpu B"),
            finished_row(spec("rpg", 0), 50.0, "cpu B")]  # fmt: skip
    progress = Progress("token", tmp_path / "runs.csv", 6, [{k: str(v) for k, v in r.items()} for r in rows], 2, print)
    assert progress.expected(spec("bonn", 2).key) == 10_000.0  # this machine's, not the 5,050 s of both pooled
    assert progress.expected(spec("rpg", 2).key) == 50.0  # none here: the other machine's
    # A kind with no finished run anywhere: no estimate (another kind's wall says nothing of it).
    assert progress.expected(spec("recurrent_ppo", 0).key) is None
    assert Progress("token", tmp_path / "runs.csv", 1, [], 2, print).expected(spec("rpg", 0).key) is None


def test_a_half_written_line_is_not_a_result(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    append_row(path, finished_row(RunSpec("CartPole-v1", "rpg", 0), 1.0, "cpu A"))
    with path.open("a") as f:
        f.write('"{""algo"": ""rpg"", ""env"": ""CartPole-v1"", ""seed"": 1')  # a stop in the middle of a line
    assert len(read_results(path)) == 1
    append_row(path, finished_row(RunSpec("CartPole-v1", "rpg", 2), 1.0, "cpu A"))  # on a line of its own
    assert [r["seed"] for r in read_results(path)] == ["0", "2"]
    assert path.read_text().splitlines()[0].split(",") == FIELDS


def test_a_results_file_of_another_version_is_refused_and_kept(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "table1_quick.csv"
    path.write_text("key,env,algo,reward\n{},CartPole-v0,rpg,200\n")
    before = path.read_bytes()
    with pytest.raises(SystemExit):
        main(["benchmark", "table1", "--quick", "--rows", "CartPole-v0:0", "--out", str(tmp_path)])
    assert "is not a results file of this version (columns ['key', 'env', 'algo', 'reward']): move it away" in (
        capsys.readouterr().err
    )
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table1_quick.csv"]  # nothing else written


def test_an_unreachable_cluster_is_a_clear_error_and_nothing_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free, so nobody answers there
    start = time.monotonic()
    with pytest.raises(SystemExit):
        main(["benchmark", "table1", "--quick", "--rows", "CartPole-v0:0", "--out", str(tmp_path / "out"),
              "--address", f"127.0.0.1:{port}"])  # fmt: skip
    assert time.monotonic() - start < 30
    assert f"no Ray cluster answers at 127.0.0.1:{port}" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_importing_the_package_and_its_cli_does_not_import_ray() -> None:
    code = ("import sys, sb3_bonn, sb3_bonn.cli, sb3_bonn.benchmarks.table1, sb3_bonn.benchmarks.pareto; "
            "print('ray' in sys.modules)")  # fmt: skip
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout == "False\n"


def test_the_time_left_takes_off_what_the_runs_going_have_done() -> None:
    # 100 s runs: the run going for 90 s has 10 s left, then the queued run follows it on its worker.
    assert time_left([(100.0, 90.0), (100.0, 0.0)], [100.0], workers=2) == pytest.approx(110)
    assert time_left([(100.0, 90.0), (100.0, 0.0)], [], workers=2) == pytest.approx(100)
    # The last run, going for 70 s of its expected 100: 30 s, not the 100 counted for it before.
    assert time_left([(100.0, 70.0)], [], workers=2) == pytest.approx(30)
    # A free worker takes a queued run at once; an overdue run counts as about to end.
    assert time_left([], [100.0, 100.0, 100.0], workers=2) == pytest.approx(200)
    assert time_left([(100.0, 150.0)], [], workers=1) == 0
    # Each run its own length: the long queued run goes to the worker that frees up first (at 10 s).
    assert time_left([(100.0, 90.0), (50.0, 0.0)], [1000.0, 10.0], workers=2) == pytest.approx(1010)


def test_a_runs_kind_leaves_out_its_seed_and_its_control_rate_only() -> None:
    coin = RunSpec("CartPole-v0", "bonn", 0, 0.5, gate="coin", gate_rate=0.23)
    assert run_kind(coin.key) == run_kind(dataclasses.replace(coin, seed=3, gate_rate=0.25).key)
    for other in (dict(gate="periodic"), dict(acquisition_cost=1.0), dict(epsilon=0.25)):
        assert run_kind(coin.key) != run_kind(dataclasses.replace(coin, **other).key)


def test_bad_sweeps_fail_before_any_run(tmp_path: Path) -> None:
    # Position is not an index of CartPole's Box observation: found while checking, nothing trained.
    bad = RunSpec("CartPole-v1", "bonn", 0, acquisition_cost=0.5, low_level=("position",), timesteps=200)
    with pytest.raises(ValueError, match=r"bonn on CartPole-v1 .* cannot be built"):
        check_specs([bad])
    good = RunSpec("CartPole-v1", "rpg", 0, timesteps=200)
    with pytest.raises(ValueError, match="cannot be built"):
        run_sweep([good, bad], tmp_path / "runs.csv", workers=1, log=lambda _: None)
    assert not read_results(tmp_path / "runs.csv")
    with pytest.raises(ValueError, match="workers must be >= 1"):
        run_sweep([good], tmp_path / "runs.csv", workers=0, log=lambda _: None)
    with pytest.raises(ValueError, match="seeds must be >= 1"):
        run_pareto(seeds=0, out=tmp_path)
    with pytest.raises(ValueError, match="must be an epsilon"):
        table1_rows(["CartPole-v0:abc"])


def test_controls_of_a_run_with_a_low_level_can_be_swept() -> None:
    row = {"key": RunSpec("Rooms2x2-v0", "bonn", 0, 1.0, 0.25, ("position",)).key, "obs_fraction": "0.2"}
    controls = control_specs([row])
    assert {c.low_level for c in controls} == {("position",)}
    assert len(dict.fromkeys(controls)) == 2  # hashable, as a sweep needs


def test_table1_with_a_failed_run_writes_what_finished_then_raises(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sb3_bonn.benchmarks.sweep as sweep
    import sb3_bonn.benchmarks.table1 as benchmark

    class FakeSweep:  # every run but R-PG finishes, instantly, keyed as a sweep keys it
        def __init__(self, results: Path, *args: object, **kwargs: object) -> None:
            self.results = Path(results)

        def check(self, specs: list[RunSpec]) -> None:
            pass

        def __enter__(self) -> "FakeSweep":
            return self

        def __exit__(self, *exc: object) -> None:
            pass

        def run(self, specs: list[RunSpec]) -> None:
            for spec in specs:
                if spec.algo != "rpg":
                    row = dict.fromkeys(FIELDS, "1")
                    row.update(key=with_settings(spec).key, env=spec.env, epsilon=spec.epsilon, algo=spec.label,
                               seed=spec.seed, low_level="", obs_fraction="0.25",
                               **{"lambda": spec.acquisition_cost or ""})  # fmt: skip
                    append_row(self.results, row)
            if any(spec.algo == "rpg" for spec in specs):
                raise RuntimeError("1 of 4 runs failed")

    monkeypatch.setattr(sweep, "Sweep", FakeSweep)
    with pytest.raises(RuntimeError, match="1 of 4 runs failed"):
        benchmark.run_table1(seeds=1, rows=["CartPole-v0:0.25"], out=tmp_path, log=lambda _: None)
    labels = sorted(r["algo"] for r in read_results(tmp_path / "table1.csv"))
    # The controls of both BONN runs ran after the failure, and the report holds every finished run.
    assert labels == ["bonn", "bonn", "bonn-coin", "bonn-coin", "bonn-periodic", "bonn-periodic", "recurrent_ppo"]
    report = (tmp_path / "table1.md").read_text()
    assert "| bonn-coin | 0.5 |" in report
    assert "| rpg |" not in report
    # A sweep of another row keeps the rows already in the results file in its report.
    with pytest.raises(RuntimeError):
        benchmark.run_table1(seeds=1, rows=["CartPole-v0:0"], out=tmp_path, log=lambda _: None)
    report = (tmp_path / "table1.md").read_text()
    assert "| CartPole-v0 | 0.0 | bonn | 0.5 |" in report
    assert "| CartPole-v0 | 0.25 | bonn | 0.5 |" in report
    # Only some algorithms: the others, and without BONN its controls, are not run.
    before = len(read_results(tmp_path / "table1.csv"))
    benchmark.run_table1(seeds=2, rows=["CartPole-v0:0"], out=tmp_path, log=lambda _: None, algos=["recurrent_ppo"])
    added = read_results(tmp_path / "table1.csv")[before:]
    assert [(r["algo"], r["seed"]) for r in added] == [("recurrent_ppo", "0"), ("recurrent_ppo", "1")]  # (no skip here)
    with pytest.raises(ValueError, match="not among the algorithms"):
        benchmark.run_table1(seeds=1, rows=["CartPole-v0:0"], out=tmp_path, algos=["a2c"])


def test_write_text_replaces_a_file_whole(tmp_path: Path) -> None:
    from sb3_bonn.common.output import write_text

    path = write_text(tmp_path / "new" / "table.md", "first\n")  # the folder is made
    assert path.read_text() == "first\n"
    write_text(path, "second\n")
    assert path.read_text() == "second\n"
    assert [p.name for p in path.parent.iterdir()] == ["table.md"]  # no temporary file left


def test_write_json_writes_numpy_numbers_as_json_numbers(tmp_path: Path) -> None:
    import json

    from sb3_bonn.common.output import write_json

    text = write_json(tmp_path / "record.json", {"steps_per_s": np.float32(1.5), "runs": [np.int64(3)], "name": "a"})
    expected = {"steps_per_s": 1.5, "runs": [3.0], "name": "a"}
    assert json.loads((tmp_path / "record.json").read_text()) == json.loads(text) == expected


def test_undominated_keeps_what_no_point_has_at_fewer_looks_and_more_reward() -> None:
    by = [(0.2, -10.0), (0.5, 3.0)]
    points = [(0.2, -10.0), (0.6, 3.0), (0.1, -100.0), (0.4, 5.0), (0.3, -12.0)]
    assert undominated(points, by) == [(0.1, -100.0), (0.4, 5.0)]  # ties are dominated


def test_pareto_report_judges_the_means_each_seed_and_the_papers_point() -> None:
    # (algo, low_level, lambda, seed, reward, obs)
    runs = [("rpg", "", "", 0, 3.0, 1.0), ("rpg", "", "", 1, 5.0, 1.0),
            ("bonn", "", "1.0", 0, 2.0, 0.5), ("bonn", "", "1.0", 1, -100.0, 0.1),
            ("bonn", "position", "1.0", 0, 3.0, 0.3), ("bonn", "position", "1.0", 1, -10.0, 0.2),
            ("bonn", "position", "2.0", 0, -10.0, 0.15), ("bonn", "position", "2.0", 1, -20.0, 0.14)]  # fmt: skip
    rows = [dict(dict.fromkeys(FIELDS, "0"), algo=a, low_level=split, seed=str(s), reward_mean=str(r), obs_fraction=str(o),
                 **{"lambda": c}) for a, split, c, s, r, o in runs]  # fmt: skip
    lines = pareto_report(rows, "Rooms2x2-v0", 0.25).splitlines()
    assert "| 1 | -49 ± 51 at 0.3 ± 0.2 (2 seeds) | -3.5 ± 6.5 at 0.25 ± 0.05 (2 seeds) |" in lines
    assert "| 2 | - | -15 ± 5 at 0.145 ± 0.005 (2 seeds) |" in lines
    assert "| R-PG (obs 1) | 4 ± 1 (2 seeds) | |" in lines
    assert "| current-room limit (obs 1) | 4.18 | |" in lines
    # The blind mean (0.3, -49) lies under x=position's (0.25, -3.5); seed 1's blind run looks
    # less than any of its position runs; the position lambda 2 mean meets -18 at <= 16%.
    assert lines[-3:] == [
        "- x=position against blind, on the means: blind points no x=position point dominates: none.",
        "- The same seed by seed (each seed's blind runs against its x=position runs): seed 0: none; "
        "seed 1: λ 1: -100.00 at 0.100.",
        "- The paper's point, about -18 at <= 16% obs, by the x=position means: λ 2: -15.00 at 0.145: met.",
    ]
    # Without the cheap position point the paper's point is not reached.
    assert pareto_report(rows[:-2], "Rooms2x2-v0", 0.25).splitlines()[-1].endswith("by the x=position means: not met.")


def test_pareto_means_each_point_over_seeds_and_marks_each_front(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sb3_bonn.benchmarks.sweep as sweep
    from sb3_bonn.common.output import pyplot

    # (algo, low_level, lambda, seed, reward, obs): blind at lambda 1 is dominated by blind at 0.5.
    runs = [("rpg", "", "", 0, -10.0, 1.0), ("rpg", "", "", 1, -12.0, 1.0),
            ("bonn", "", "0.5", 0, -20.0, 0.5), ("bonn", "", "0.5", 1, -22.0, 0.3),
            ("bonn", "", "1.0", 0, -30.0, 0.5), ("bonn", "", "1.0", 1, -30.0, 0.5),
            ("bonn", "position", "0.5", 0, -15.0, 0.2), ("bonn", "position", "0.5", 1, -15.0, 0.2),
            ("bonn", "position", "1.0", 0, -25.0, 0.1), ("bonn", "position", "1.0", 1, -27.0, 0.1)]  # fmt: skip

    def fake_sweep(specs, *args, **kwargs):
        assert len(specs) == len(runs)
        return [dict(dict.fromkeys(FIELDS, "0"), algo=a, low_level=split, seed=str(s), reward_mean=str(r), obs_fraction=str(o),
                     **{"lambda": c}) for a, split, c, s, r, o in runs]  # fmt: skip

    monkeypatch.setattr(sweep, "run_sweep", fake_sweep)
    plt = pyplot()
    figures: list = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read what was drawn
    png = run_pareto(env="Rooms2x2-v0", epsilon=0.25, lambdas=(0.5, 1.0), seeds=2, out=tmp_path, log=lambda _: None)
    assert png.exists()
    report = (tmp_path / "pareto_Rooms2x2-v0_eps0.25.md").read_text().splitlines()
    assert report[-3].endswith("on the means: blind points no x=position point dominates: none.")
    assert report[-1].endswith("by the x=position means: not met.")  # -26 at 0.1 and -15 at 0.2
    (ax,) = figures[0].axes
    # each run faint beside the means, in its setting's colour: blind's four, position's four
    drawn = [sorted(map(tuple, c.get_offsets().tolist())) for c in ax.collections]
    assert drawn == [[(0.3, -22.0), (0.5, -30.0), (0.5, -30.0), (0.5, -20.0)],
                     [(0.1, -27.0), (0.1, -25.0), (0.2, -15.0), (0.2, -15.0)]]  # fmt: skip
    from matplotlib.colors import to_rgb

    fronts = [line for line in ax.lines if line.get_label().startswith("BONN")]
    assert [tuple(c.get_facecolor()[0][:3]) for c in ax.collections] == [to_rgb(line.get_color()) for line in fronts]
    # Every mean is drawn, on the front or off it: blind's lambda 1 point (0.5, -30) is dominated.
    assert [list(map(tuple, line.get_xydata().tolist())) for line in fronts] == [[(0.4, -21.0)], [(0.1, -26.0), (0.2, -15.0)]]
    means = [sorted(map(tuple, line.get_xydata().tolist())) for line in ax.lines if line.get_linestyle() == "None"]
    assert means == [[(0.4, -21.0), (0.5, -30.0)], [(0.1, -26.0), (0.2, -15.0)]]
    with (tmp_path / "pareto_Rooms2x2-v0_eps0.25_front.csv").open() as f:
        front = [(r["setting"], r["lambda"], float(r["obs_fraction"]), float(r["reward_mean"]), r["on_front"])
                 for r in csv.DictReader(f)]  # fmt: skip
    assert front == [("blind", "0.5", 0.4, -21.0, "True"), ("blind", "1.0", 0.5, -30.0, "False"),
                     ("x=position", "0.5", 0.2, -15.0, "True"), ("x=position", "1.0", 0.1, -26.0, "True"),
                     ("rpg", "", 1.0, -11.0, ""),
                     ("current-room limit", "", 1.0, pytest.approx(4.1754, abs=1e-4), "")]  # fmt: skip


def test_a_spec_without_a_target_keeps_its_key_and_a_target_enters_it() -> None:
    spec = RunSpec("Rooms2x2-v0", "bonn", 0, 2.0, 0.25, ("position",), settings="ddaf6e577d24")
    # The key of this run as benchmarks/results/pareto_Rooms2x2-v0_eps0.25_runs.csv holds it.
    assert spec.key == (
        '{"acquisition_cost":2.0,"algo":"bonn","env":"Rooms2x2-v0","epsilon":0.25,"gate":"learned",'
        '"gate_rate":null,"low_level":["position"],"seed":0,"settings":"ddaf6e577d24","timesteps":null}'
    )
    assert spec.model_kwargs()["overrides"] == {}
    target = RunSpec("CartPole-v0", "bonn", 1, epsilon=0.0, low_level=(0, 2), timesteps=2000, target_obs_rate=0.05)
    assert '"target_obs_rate":0.05' in target.key
    assert RunSpec.from_key(target.key) == target
    assert RunSpec.from_key(spec.key) == spec
    assert target.run_name == "CartPole-v0_eps0_bonn_target0.05_x=0-2_steps2000_seed1"
    # The multiplier replaces the file's warm-up of lambda (as `sb3-bonn train --target-obs-rate`).
    assert target.model_kwargs()["overrides"] == {"cost_warmup": 0.0, "target_obs_rate": 0.05}
    coin = dataclasses.replace(target, gate="coin", gate_rate=0.1)
    assert coin.model_kwargs()["overrides"] == {
        "cost_warmup": 0.0, "target_obs_rate": 0.05, "policy_kwargs": {"gate": "coin", "gate_rate": 0.1}
    }  # fmt: skip
    assert run_kind(target.key) != run_kind(dataclasses.replace(target, target_obs_rate=0.1).key)


def test_a_results_file_without_the_target_columns_reads_and_takes_them_on_append(tmp_path: Path) -> None:
    path = tmp_path / "runs.csv"
    old = finished_row(RunSpec("CartPole-v1", "rpg", 0), 1.0, "cpu A")
    with path.open("w", newline="") as f:  # a file written before target rates
        writer = csv.DictWriter(f, fieldnames=EARLIER_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerow(old)
    (before,) = read_results(path)
    assert before["key"] == old["key"]
    assert before["target_obs_rate"] == before["final_lambda"] == ""
    target = RunSpec("CartPole-v1", "bonn", 0, target_obs_rate=0.1)
    append_row(path, {**finished_row(target, 2.0, "cpu A"), "target_obs_rate": 0.1, "final_lambda": 0.75})
    assert path.read_text().splitlines()[0].split(",") == FIELDS  # the file takes the new columns
    first, second = read_results(path)
    assert first == before
    assert (second["key"], second["target_obs_rate"], second["final_lambda"]) == (target.key, "0.1", "0.75")


def target_rows(runs: list[tuple]) -> list[dict]:
    """Result rows of (algo, low_level, target, seed, reward, obs, final lambda), the rest made up."""
    return [dict(dict.fromkeys(FIELDS, "0"), algo=a, low_level=split, target_obs_rate=t, seed=str(s), reward_mean=str(r),
                 obs_fraction=str(o), final_lambda=lam, **{"lambda": ""}) for a, split, t, s, r, o, lam in runs]  # fmt: skip


def test_pareto_report_over_targets_says_which_points_hold_their_target() -> None:
    rows = target_rows([
        ("rpg", "", "", 0, 200.0, 1.0, ""),
        ("bonn", "", "0.05", 0, 190.0, 0.05, "1.0"), ("bonn", "", "0.05", 1, 170.0, 0.068, "0.5"),
        ("bonn", "", "0.1", 0, 200.0, 0.04, "0.0"), ("bonn", "", "0.1", 1, 200.0, 0.05, "0.0"),
        ("bonn", "0 2", "0.05", 0, 195.0, 0.052, "0.25"), ("bonn", "0 2", "0.05", 1, 199.0, 0.058, "0.75"),
        ("bonn", "0 2", "0.1", 0, 200.0, 0.092, "0.0"), ("bonn", "0 2", "0.1", 1, 200.0, 0.1, "0.2"),
    ])  # fmt: skip
    lines = pareto_report(rows, "CartPole-v0", 0.0, by="target_obs_rate").splitlines()
    assert "| target | blind | x=0+2 |" in lines
    assert "| 0.05 | 180 ± 10 at 0.059 ± 0.009 (2 seeds) | 197 ± 2 at 0.055 ± 0.003 (2 seeds) |" in lines
    assert "| 0.1 | 200 ± 0 at 0.045 ± 0.005 (2 seeds) | 200 ± 0 at 0.096 ± 0.004 (2 seeds) |" in lines
    # blind at 0.05: mean 0.059, within 0.01; at 0.1: mean 0.045, 0.055 under (a constraint the task does not bind).
    assert ("| 0.05 | obs 0.059, within (1 of 2 seeds within); λ at the end 0.75 ± 0.25 | "
            "obs 0.055, within (2 of 2 seeds within); λ at the end 0.5 ± 0.25 |") in lines  # fmt: skip
    assert ("| 0.1 | obs 0.045, off by -0.055 (0 of 2 seeds within); λ at the end 0 ± 0 | "
            "obs 0.096, within (2 of 2 seeds within); λ at the end 0.1 ± 0.1 |") in lines  # fmt: skip
    # The means (0.059, 180) and (0.045, 200) blind against x=0+2's (0.055, 197) and (0.096, 200).
    assert lines[-2:] == [
        "- x=0+2 against blind, on the means: blind points no x=0+2 point dominates: target 0.1: 200.00 at 0.045.",
        "- The same seed by seed (each seed's blind runs against its x=0+2 runs): seed 0: target 0.05: 190.00 at 0.050, "
        "target 0.1: 200.00 at 0.040; seed 1: target 0.1: 200.00 at 0.050.",
    ]
    with pytest.raises(ValueError, match="swept over one of"):
        pareto_report(rows, "CartPole-v0", 0.0, by="seed")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--lambdas", "0.5", "--targets", "0.05"], "argument --targets: not allowed with argument --lambdas"),
        (["--targets", "0"], "argument --targets: a target rate is a fraction of the steps, in (0, 1]; got '0'"),
        (["--targets", "0.05", "1.5"], "in (0, 1]; got '1.5'"),
        (["--targets", "five"], "in (0, 1]; got 'five'"),
    ],
)
def test_bad_targets_are_refused_before_any_run(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import sb3_bonn.benchmarks.sweep as sweep

    monkeypatch.setattr(sweep, "run_sweep", lambda *a, **k: pytest.fail("a run started"))
    with pytest.raises(SystemExit) as exit_info:
        main(["benchmark", "pareto", "--env", "CartPole-v0", "--low-level", "0", "--out", str(tmp_path), *argv])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    bad = [(dict(lambdas=[0.5], targets=[0.05]), "lambdas or targets, not both"),
           (dict(targets=[]), "non-empty list of rates"), (dict(targets=[0.05, -0.1]), r"in \(0, 1\]")]  # fmt: skip
    for kwargs, match in bad:
        with pytest.raises(ValueError, match=match):
            run_pareto("CartPole-v0", 0.0, low_level=(0,), out=tmp_path, **kwargs)
    assert not list(tmp_path.iterdir())
