"""The README's quick example, the generated tables of the pages, the results page and the API docs."""

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def marked_code(text: str, kind: str, name: str) -> str:
    """The fenced code between ``<!-- kind:name -->`` and ``<!-- /kind:name -->``."""
    match = re.search(rf"<!-- {kind}:{name} -->\n```\w*\n(.*?)```\n<!-- /{kind}:{name} -->", text, flags=re.S)
    assert match, f"README.md has no {kind}:{name} block"
    return match.group(1)


def load_report() -> ModuleType:
    spec = importlib.util.spec_from_file_location("report", ROOT / "benchmarks" / "report.py")
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_quick_example_runs_as_written_and_prints_what_it_shows(tmp_path: Path) -> None:
    readme = (ROOT / "README.md").read_text()
    code, shown = marked_code(readme, "example", "quickstart"), marked_code(readme, "output", "quickstart")
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout == shown


def test_results_page_is_short_and_its_tables_are_the_results_files() -> None:
    assert len((ROOT / "benchmarks" / "README.md").read_text().splitlines()) <= 250
    # Every generated table of README.md and benchmarks/README.md is what the files give now.
    assert load_report().main(["--check"]) == 0


def test_fill_replaces_a_marked_table_and_refuses_an_unknown_one() -> None:
    report = load_report()
    text = "above\n<!-- report:x -->\nold\n<!-- /report:x -->\nbelow\n"
    assert report.fill(text, {"x": ["new", "rows"]}) == "above\n<!-- report:x -->\nnew\nrows\n<!-- /report:x -->\nbelow\n"
    with pytest.raises(KeyError, match="names no table"):
        report.fill(text, {})


def row(env: str, epsilon: float, algo: str, lam: float | None, seed: int, reward: float, obs: float) -> dict[str, str]:
    return {"env": env, "epsilon": str(epsilon), "algo": algo, "lambda": "" if lam is None else str(lam), "seed": str(seed),
            "reward_mean": str(reward), "obs_fraction": str(obs), "wall_s": "10", "key": '{"timesteps": null}'}  # fmt: skip


def test_verdicts_and_their_criteria_by_hand() -> None:
    report = load_report()
    # BONN, CartPole eps 0 lambda 0.5: the paper's 199.7 at 6%.
    rows = [row("CartPole-v0", 0.0, "bonn", 0.5, s, r, o) for s, (r, o) in enumerate([(199.0, 0.05), (200.0, 0.06)])]
    assert report.verdict("CartPole-v0", 0.0, "bonn", 0.5, rows) == "no: 0.20 under 199.7"
    rows = [row("CartPole-v0", 0.0, "bonn", 0.5, 0, 200.0, 0.07)]
    assert report.verdict("CartPole-v0", 0.0, "bonn", 0.5, rows) == "no: obs 1.0 points over"
    rows = [row("CartPole-v0", 0.0, "bonn", 0.5, 0, 199.7, 0.06)]
    assert report.verdict("CartPole-v0", 0.0, "bonn", 0.5, rows) == "**yes**"
    # R-PG on the noisy rooms is judged against the current-room limit less 1, not the paper's -14.9.
    text, needed = report.criterion("Rooms3x3-v0", 0.25, "rpg", None)
    assert needed == pytest.approx(-14.36, abs=0.005)
    assert "current-room limit -13.36" in text
    rows = [row("Rooms3x3-v0", 0.25, "rpg", None, 0, -14.82, 1.0)]
    assert report.verdict("Rooms3x3-v0", 0.25, "rpg", None, rows) == "no: 0.46 under -14.36"
    # Elsewhere within 2% of the paper: LunarLander's 227.3 less 4.546.
    assert report.criterion("LunarLander-v3", 0.0, "rpg", None)[1] == pytest.approx(222.754)
    assert report.spread([1.0, 3.0]) == "2.00 ± 1"
    assert report.spread([0.1, 0.3], percent=True) == "20.0 ± 10.0%"


def test_speed_table_reads_one_environment_or_several(tmp_path: Path) -> None:
    report = load_report()
    summary = {"A2C MlpPolicy": {"steps_per_s_median": 100.0, "ratio_to_a2c_median": 1.0},
               "BONN": {"steps_per_s_median": 250.0, "ratio_to_a2c_median": 2.5}}  # fmt: skip
    rounds = [{"A2C MlpPolicy": 90.0, "BONN": 250.0}, {"A2C MlpPolicy": 100.0, "BONN": 240.0}]
    (tmp_path / "speed.json").write_text(json.dumps({"env": "CartPole-v0", "rounds": rounds, "summary": summary}))
    one = report.speed_table(tmp_path)
    assert one[-1] == "| CartPole-v0 | BONN | 250 / 240 | 250 | 2.50 |"
    entry = {"rounds": rounds, "summary": summary}
    (tmp_path / "speed.json").write_text(json.dumps({"envs": {"CartPole-v0": entry, "Rooms3x3-v0": entry}}))
    assert report.speed_table(tmp_path)[2:] == one[2:] + [line.replace("CartPole-v0", "Rooms3x3-v0") for line in one[2:]]


def test_docs_build_without_warnings(tmp_path: Path) -> None:
    out = tmp_path / "html"
    build = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(ROOT / "docs"),
                            str(out)], capture_output=True, text=True)  # fmt: skip
    assert build.returncode == 0, build.stderr
    api = (out / "modules" / "bonn.html").read_text()
    assert 'id="sb3_bonn.BONN"' in api
    assert 'id="sb3_bonn.BonnPolicy"' in api
    cli = (out / "guide" / "cli.html").read_text()
    assert "--timesteps" in cli
    assert "a minimum: training ends with the first whole batch" in cli
