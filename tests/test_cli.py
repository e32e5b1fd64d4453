import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch as th

from sb3_bonn import BONN, RPG, evaluate
from sb3_bonn.benchmarks.runs import FIELDS
from sb3_bonn.benchmarks.table1 import table1_rows
from sb3_bonn.cli import build_parser, format_result, main, parse_low_level, table1_epilog
from sb3_bonn.common.wrappers import ActionNoiseWrapper
from sb3_bonn.zoo import build, load_hyperparams, load_model, make_env_source


def test_train_save_and_eval_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bonn.zip"
    main(["train", "--algo", "bonn", "--env", "CartPole-v1", "--acquisition-cost", "0.25", "--low-level", "0", "2",
          "--n-envs", "2", "--timesteps", "4e2", "--seed", "0", "--save", str(path), "--eval-episodes", "2",
          "--tensorboard-log", str(tmp_path / "tb"), "--set", "gamma=0.9", "learning_rate=lin_0.02",
          "--set", "policy_kwargs=dict(n_gru=7)"])  # fmt: skip
    out = capsys.readouterr().out
    model = BONN.load(path)
    # The final evaluation is on the benchmarks' evaluation seed, not on the training's first episodes.
    assert format_result(evaluate(model, "CartPole-v1", n_eval_episodes=2, seed=10_000)) in out
    assert model.gamma == 0.9
    assert model.learning_rate(0.5) == pytest.approx(0.01)  # the decaying rate, half-way
    assert model.policy.n_gru == 7
    assert model.acquisition_cost == 0.25
    assert model.low_level == [0, 2]
    assert model.n_envs == 2
    assert model.num_timesteps >= 400
    assert any((tmp_path / "tb").iterdir())
    main(["eval", str(path), "--env", "CartPole-v1", "--episodes", "3", "--json", "--seed", "1"])
    result = json.loads(capsys.readouterr().out.strip())
    # The command's numbers are evaluate()'s on the same seed, the model wrapped as it was trained.
    assert result == evaluate(BONN.load(path), "CartPole-v1", n_eval_episodes=3, seed=1)
    main(["eval", str(path), "--env", "CartPole-v1", "--episodes", "2", "--low-level", "0", "2"])
    assert "reward_mean" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["eval", str(path), "--env", "CartPole-v1", "--episodes", "2", "--low-level", "1"])
    assert "the model was trained with low_level=[0, 2], not [1]" in capsys.readouterr().err


def test_build_merges_policy_kwargs_into_the_files_and_load_model_finds_every_algorithm(tmp_path: Path) -> None:
    (tmp_path / "bonn.yml").write_text('CartPole-v1:\n  policy_kwargs: "dict(n_gru=7, n_x=3)"\n  n_episodes: 3\n')
    model, _ = build("bonn", "CartPole-v1", hyperparams=tmp_path, overrides={"policy_kwargs": {"n_gru": 9}})
    assert (model.policy.n_gru, model.policy.n_x, model.n_episodes) == (9, 3, 3)
    (tmp_path / "recurrent_ppo.yml").write_text("CartPole-v1:\n  n_steps: 16\n  batch_size: 16\n")
    peer, _ = build("recurrent_ppo", "CartPole-v1", hyperparams=tmp_path, seed=0)
    for m in (model, peer):
        m.save(tmp_path / "m.zip")
        assert type(load_model(tmp_path / "m.zip")) is type(m)


def test_rpg_through_the_console_script(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "sb3-bonn"
    path = tmp_path / "rpg.zip"
    subprocess.run([str(script), "train", "--algo", "rpg", "--env", "CartPole-v1", "--timesteps", "300", "--seed", "0",
                    "--save", str(path), "--eval-episodes", "0"], check=True, capture_output=True)  # fmt: skip
    out = subprocess.run([str(script), "eval", str(path), "--env", "CartPole-v1", "--episodes", "2", "--json", "--seed", "3"],
                         check=True, capture_output=True, text=True).stdout  # fmt: skip
    assert json.loads(out) == evaluate(RPG.load(path), "CartPole-v1", n_eval_episodes=2, seed=3)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--algo", "rpg", "--env", "CartPole-v1", "--acquisition-cost", "1"], "for BONN"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--acquisition-cost", "-1"], ">= 0"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--low-level", "7"], "out of range"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--timesteps", "0"], "timesteps"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--timesteps", "1.5e2x"], "not a number of steps"),
        (["benchmark", "pareto", "--timesteps", "2.5"], "whole number"),
        (["eval", "missing.zip", "--env", "CartPole-v1"], "missing.zip"),
        (["train", "--algo", "rpg", "--env", "CartPole-v1", "--set", "gamma"], "NAME=VALUE with NAME a keyword"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--set", "acquisition_cost=1"], "use --acquisition-cost"),
        (["train", "--algo", "bonn", "--env", "OracleMaze-v0", "--env-kwargs", "lazy"], "NAME:VALUE with NAME a keyword"),
        (["train", "--algo", "bonn", "--env", "Rooms3x3-v0", "--env-kwargs", "epsilon:0.1"], "use --epsilon"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--env-kwargs", "foo:1"], "unexpected keyword argument 'foo'"),
        (["train", "--algo", "bonn", "--env", "CartPole-v1", "--set", "gate=coin"], "BonnPolicy's, so pass it in policy_"),
        (["train", "--algo", "rpg", "--env", "CartPole-v1", "--set", "n_step=5"], "RPG takes no keyword 'n_step'"),
        (["--threads", "0", "train", "--algo", "rpg", "--env", "CartPole-v1"], "--threads: must be >= 1, got 0"),
        (["train", "--algo", "rpg", "--env", "CartPole-v1", "--eval-episodes", "-1"], "must be >= 0, got -1"),
        (["benchmark", "table1", "--workers", "0"], "--workers: must be >= 1"),
        (["benchmark", "table1", "--seeds", "two"], "not a whole number: 'two'"),
        (["benchmark", "table1", "--rows", "CartPole-v0:abc"], "must be an epsilon"),
        (
            ["benchmark", "pareto", "--env", "CartPole-v0", "--timesteps", "200", "--out", "/nonexistent-dir"],
            "cannot be built",
        ),
    ],
)
def test_bad_input_is_a_clear_error(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_traceback_raises_the_error_itself() -> None:
    with pytest.raises(ValueError, match="finite number >= 0, got -1"):
        main(["--traceback", "train", "--algo", "bonn", "--env", "CartPole-v1", "--acquisition-cost", "-1"])


def test_hyperparams_in_rl_zoo_format(tmp_path: Path) -> None:
    (tmp_path / "bonn.yml").write_text(
        "CartPole-v1:\n  n_timesteps: !!float 2e5\n  policy: 'BonnPolicy'\n  n_envs: 4\n"
        "  learning_rate: 0.02\n  policy_kwargs: \"dict(n_gru=7, option_model='linear')\"\n"
    )
    params = load_hyperparams("bonn", "CartPole-v1", tmp_path)
    assert params == {"n_timesteps": 2e5, "policy": "BonnPolicy", "n_envs": 4, "learning_rate": 0.02,
                      "policy_kwargs": {"n_gru": 7, "option_model": "linear"}}  # fmt: skip
    with pytest.warns(UserWarning, match="has no entry for Unknown-v0: bonn trains with the constructor's defaults"):
        assert load_hyperparams("bonn", "Unknown-v0", tmp_path) == {}
    with pytest.warns(UserWarning, match=r"no hyperparameter file .*rpg\.yml"):
        assert load_hyperparams("rpg", "CartPole-v1", tmp_path) == {}  # a folder without rpg.yml: the defaults
    with pytest.raises(FileNotFoundError, match=r"no hyperparameter file or folder .*typo\.yml"):
        load_hyperparams("bonn", "CartPole-v1", tmp_path / "typo.yml")
    (tmp_path / "rpg.yml").write_text("CartPole-v1:\n  learning_rate: lin_0.02\n")
    schedule = load_hyperparams("rpg", "CartPole-v1", tmp_path)["learning_rate"]
    assert schedule(1.0) == pytest.approx(0.02)
    assert schedule(0.25) == pytest.approx(0.005)
    (tmp_path / "recurrent_ppo.yml").write_text(
        'CartPole-v1:\n  policy_kwargs: "dict(activation_fn=nn.ReLU, net_arch=dict(pi=[64], vf=[64]))"\n'
    )
    nested = load_hyperparams("recurrent_ppo", "CartPole-v1", tmp_path)["policy_kwargs"]
    assert nested == {"activation_fn": th.nn.ReLU, "net_arch": {"pi": [64], "vf": [64]}}
    assert parse_low_level(["1", "3"]) == [1, 3]
    assert parse_low_level(["position"]) == ["position"]
    assert parse_low_level(None) is None


def test_hyperparams_variants_apply_to_their_setting_only(tmp_path: Path) -> None:
    (tmp_path / "bonn.yml").write_text(
        'CartPole-v1:\n  n_timesteps: 100\n  acquisition_cost: 0.5\n  policy_kwargs: "dict(n_gru=7, n_x=3)"\n'
        "  variants:\n"
        "    - when: {epsilon: 0.25, acquisition_cost: 1}\n      n_timesteps: 300\n      cost_warmup: 0.5\n"
        '    - when: {low_level: [position]}\n      policy_kwargs: "dict(n_gru=9)"\n'
    )
    assert load_hyperparams("bonn", "CartPole-v1", tmp_path) == {
        "n_timesteps": 100, "acquisition_cost": 0.5, "policy_kwargs": {"n_gru": 7, "n_x": 3}}  # fmt: skip
    assert load_hyperparams("bonn", "CartPole-v1", tmp_path, epsilon=0.25)["n_timesteps"] == 100  # the file's lambda is 0.5
    noisy = load_hyperparams("bonn", "CartPole-v1", tmp_path, epsilon=0.25, acquisition_cost=1.0)
    assert (noisy["n_timesteps"], noisy["cost_warmup"]) == (300, 0.5)
    assert load_hyperparams("bonn", "CartPole-v1", tmp_path, low_level=["position"])["policy_kwargs"] == {"n_gru": 9, "n_x": 3}
    (tmp_path / "rpg.yml").write_text("CartPole-v1:\n  variants:\n    - when: {seed: 1}\n      n_envs: 2\n")
    with pytest.raises(ValueError, match="'when' mapping"):
        load_hyperparams("rpg", "CartPole-v1", tmp_path)
    (tmp_path / "rpg.yml").write_text("CartPole-v1:\n  variants:\n    - when: {low_level: position}\n      n_envs: 2\n")
    with pytest.raises(ValueError, match="tests low_level 'position': write it as a list"):
        load_hyperparams("rpg", "CartPole-v1", tmp_path)


def test_shipped_hyperparams_cover_cartpole() -> None:
    # The settings benchmarks/README.md reports for the CartPole rows of Table 1.
    bonn, rpg = load_hyperparams("bonn", "CartPole-v0", acquisition_cost=2.0), load_hyperparams("rpg", "CartPole-v0")
    assert (bonn["n_timesteps"], bonn["n_envs"], bonn["n_episodes"], bonn["gamma"]) == (3e6, 8, 32, 0.98)
    # At lambda 0.5 (the entry's) with noise: 8 M steps, the rate held at 0.03 for the first 4 M; without
    # noise the fast path's batch of 128 batched environments and episodes, 16 M steps from a rate of 0.06.
    lambda05 = load_hyperparams("bonn", "CartPole-v0", epsilon=0.25)
    assert (lambda05["n_timesteps"], lambda05["learning_rate"](0.6), lambda05["learning_rate"](0.25)) == (8e6, 0.03, 0.015)
    assert lambda05["learning_rate"](1.0) == 0.03 != bonn["learning_rate"](0.6)
    assert lambda05["n_envs"] == 8
    fast = load_hyperparams("bonn", "CartPole-v0", epsilon=0.0)
    assert (fast["n_timesteps"], fast["n_envs"], fast["n_episodes"], fast["learning_rate"](0.6)) == (1.6e7, 128, 128, 0.06)
    assert fast["policy_kwargs"] == {"n_x": 5, "n_y": 5, "n_gru": 8, "option_model": "gru"}  # a state of 8 there
    assert bonn["policy_kwargs"] == {"n_x": 5, "n_y": 5, "n_gru": 5, "option_model": "gru"}
    lambda1 = {eps: load_hyperparams("bonn", "CartPole-v0", epsilon=eps, acquisition_cost=1.0) for eps in (0.0, 0.25)}
    # The later variant overrides the earlier at epsilon 0 only: lambda reaches 1 at 2.25 M in both.
    assert {eps: (p["n_timesteps"], p["cost_warmup"]) for eps, p in lambda1.items()} == {0.0: (6e6, 0.375), 0.25: (4.5e6, 0.5)}
    assert (rpg["n_timesteps"], load_hyperparams("rpg", "CartPole-v0", epsilon=0.25)["n_timesteps"]) == (5e5, 1e6)
    # LunarLander at lambda 5: warmed up over three quarters without noise; with it, held at 0 for a quarter first.
    lunar = {eps: load_hyperparams("bonn", "LunarLander-v3", epsilon=eps, acquisition_cost=5.0) for eps in (0.0, 0.25)}
    schedules = {eps: (p.get("cost_delay", 0.0), p["cost_warmup"]) for eps, p in lunar.items()}
    assert schedules == {0.0: (0.0, 0.75), 0.25: (0.25, 0.5)}
    assert (lunar[0.25]["learning_rate"], lunar[0.25]["policy_kwargs"]["n_gru"]) == (0.001, 64)
    # The noisy rooms: R-PG's standardised advantages and entropy bonus, lambda held at 0 for a third;
    # neither the noiseless row nor the x = position agent takes them.
    noisy_rooms = load_hyperparams("bonn", "Rooms3x3-v0", epsilon=0.25)
    assert (noisy_rooms["n_timesteps"], noisy_rooms["n_envs"], noisy_rooms["cost_delay"]) == (3.6e7, 8, 0.3333)
    assert (noisy_rooms["normalize_advantage"], noisy_rooms["ent_coef"]) == (True, 0.01)
    assert noisy_rooms["learning_rate"](0.5) == 0.003
    noiseless, position = (
        load_hyperparams("bonn", "Rooms3x3-v0"),
        load_hyperparams("bonn", "Rooms3x3-v0", epsilon=0.25, low_level=["position"]),
    )
    for others in (noiseless, position):
        assert "normalize_advantage" not in others
        assert others["cost_delay"] != 0.3333
    for algo in ("bonn", "rpg", "recurrent_ppo"):  # every Table 1 environment has its entry
        for env in ("CartPole-v0", "Rooms3x3-v0", "LunarLander-v3"):
            assert load_hyperparams(algo, env)["n_timesteps"] > 0, (algo, env)


def test_lunar_lander_blind_with_noise(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "lunar.zip"
    main(["train", "--algo", "bonn", "--env", "LunarLander-v3", "--epsilon", "0.25", "--timesteps", "300", "--n-envs", "2",
          "--seed", "0", "--save", str(path), "--eval-episodes", "0"])  # fmt: skip
    main(["eval", str(path), "--env", "LunarLander-v3", "--epsilon", "0.25", "--episodes", "2", "--json", "--seed", "0"])
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["length_mean"] > 20  # a falling lander takes tens of steps
    noisy = make_env_source("LunarLander-v3", 0.25)()  # what --epsilon trains and evaluates on
    assert isinstance(noisy, ActionNoiseWrapper)
    assert noisy.epsilon == 0.25
    model = BONN.load(path)
    assert model.observation_space["y"].shape == (8,)  # blind: the whole observation is y
    assert model.action_space.nvec.tolist() == [2, 4]


def test_schedules_by_hand() -> None:
    from sb3_bonn.zoo import parse_schedule

    assert parse_schedule(0.01) == 0.01
    assert parse_schedule("lin_0.02")(0.25) == pytest.approx(0.005)  # a quarter of the training left
    held = parse_schedule("lin_0.003_from_0.4")
    # Held for the first 40% of the training (progress remaining 1 to 0.6), then down to 0.
    assert [held(p) for p in (1.0, 0.6, 0.3, 0.0)] == pytest.approx([0.003, 0.003, 0.0015, 0.0])
    for bad, match in (("exp_0.1", "must be a number"), ("lin_x", "must be a number"), ("lin_0.1_from_1.5", r"\[0, 1\)")):
        with pytest.raises(ValueError, match=match):
            parse_schedule(bad)


def parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parser and every parser of its commands, down the tree."""
    found = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                found += parsers(sub)
    return found


def test_every_flag_of_every_command_has_help_with_its_default() -> None:
    everything = parsers(build_parser())
    assert {p.prog for p in everything} >= {"sb3-bonn train", "sb3-bonn eval", "sb3-bonn benchmark table1",
                                            "sb3-bonn benchmark pareto", "sb3-bonn analyze"}  # fmt: skip
    for p in everything:
        for action in p._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            name = f"{p.prog} {action.option_strings or action.dest}"
            assert action.help, f"{name} has no help"
            if action.option_strings and action.default not in (None, False):
                assert "(default" in action.help or "default:" in action.help, f"{name} does not say its default"
        if p.prog.count(" ") >= 1 and p.prog != "sb3-bonn benchmark":
            assert "examples:" in (p.epilog or ""), f"{p.prog} has no examples"
        # The description is plain text: no reStructuredText markup in the terminal.
        assert "``" not in (p.description or "") + (p.epilog or "")


def test_table1_help_lists_every_row_with_its_cost(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["benchmark", "table1", "--help"])
    out = capsys.readouterr().out
    for env, eps in table1_rows():
        assert f"{env}:{eps:g} " in out
    # The cost of a seed: the mean wall of each kind of run measured, summed.
    path = tmp_path / "table1.csv"
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, FIELDS)
        writer.writeheader()
        for algo, wall in (("rpg", 3600), ("recurrent_ppo", 1800), ("recurrent_ppo", 5400)):
            writer.writerow(dict.fromkeys(FIELDS, "") | {"key": "{}", "env": "CartPole-v0", "epsilon": "0.0", "algo": algo,
                                                        "wall_s": wall})  # fmt: skip
    epilog = table1_epilog(path)
    assert "CartPole-v0:0       lambda 0.5, 1: 8 runs a seed, 2.0 core-hours for the 2 measured" in epilog
    assert "CartPole-v0:0.25    lambda 0.5, 1: 8 runs a seed, 0.0 core-hours for the 0 measured" in epilog


def test_train_says_its_budget_and_eval_is_seeded_by_default(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bonn.yml").write_text("CartPole-v0:\n  n_timesteps: 300\n  n_envs: 2\n")
    path = tmp_path / "bonn.zip"
    main(["train", "--algo", "bonn", "--env", "CartPole-v0", "--seed", "0", "--save", str(path), "--eval-episodes", "0",
          "--hyperparams", str(tmp_path)])  # fmt: skip
    out = capsys.readouterr().out
    assert "for at least 300 steps (the hyperparameter file's n_timesteps; whole batches of episodes)" in out
    script = Path(sys.executable).parent / "sb3-bonn"
    runs = [subprocess.run([str(script), "eval", str(path), "--env", "CartPole-v0", "--episodes", "5", "--json"],
                           check=True, capture_output=True, text=True) for _ in range(2)]  # fmt: skip
    assert runs[0].stdout == runs[1].stdout
    assert json.loads(runs[0].stdout) == evaluate(BONN.load(path), "CartPole-v0", n_eval_episodes=5, seed=0)
    # gymnasium's notice that CartPole-v0 is out of date, which the paper's setting needs, is silenced.
    assert "out of date" not in runs[0].stderr


def test_an_environment_registered_by_a_module_trains_from_module_and_id(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "my_task_module.py").write_text(
        "import gymnasium as gym\n"
        "gym.register(id='MyTaskFromModule-v0', entry_point='gymnasium.envs.classic_control:CartPoleEnv',\n"
        "             max_episode_steps=50)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert make_env_source("my_task_module:MyTaskFromModule-v0")().spec.id == "MyTaskFromModule-v0"
    (tmp_path / "bonn.yml").write_text("my_task_module:MyTaskFromModule-v0:\n  n_timesteps: 100\n")
    model, steps = build("bonn", "my_task_module:MyTaskFromModule-v0", hyperparams=tmp_path, seed=0)
    assert model.env.get_attr("spec")[0].id == "MyTaskFromModule-v0"
    assert steps == 100


def test_env_kwargs_reach_the_training_and_the_evaluation(capsys: pytest.CaptureFixture[str]) -> None:
    # The maze's time limit cut to 30 steps (its own: 200), in the training and in the evaluation
    # after it; the lazy form is the one trained.
    argv = ["train", "--algo", "bonn", "--env", "OracleMaze-v0", "--env-kwargs", "lazy:True", "max_episode_steps:30",
            "--timesteps", "300", "--n-envs", "2", "--seed", "0", "--eval-episodes", "3"]  # fmt: skip
    main(argv)
    numbers = {k: float(v) for k, v in (line.split() for line in capsys.readouterr().out.splitlines()[-5:])}
    assert numbers["length_mean"] == 30.0  # an untrained policy finds no goal in 30 steps
    model, _ = build("bonn", "OracleMaze-v0", env_kwargs={"lazy": True, "max_episode_steps": 30})
    assert model.get_env().get_attr("lazy")[0] is True
    assert model.get_env().get_attr("max_episode_steps")[0] == 30
