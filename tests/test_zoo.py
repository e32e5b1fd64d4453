"""BONN and R-PG inside rl-zoo3: train, enjoy, plot_train, the tuner, the one hyperparameter file."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import optuna
import pytest
import yaml
from stable_baselines3.common.utils import ConstantSchedule

from sb3_bonn import BONN, RPG, evaluate
from sb3_bonn.cli import main
from sb3_bonn.zoo import HeldLinearSchedule, apply_variants, parse_schedule, read_entry

# rl-zoo3 is imported inside the tests: importing it replaces gymnasium's TimeLimit by its own
# (which adds info["TimeLimit.truncated"]), and that must not reach the other test files.


@pytest.fixture(autouse=True, scope="module")
def _gymnasium_time_limit_restored() -> Any:
    import gymnasium

    modules = (gymnasium.wrappers, gymnasium.wrappers.common, gymnasium.envs.registration)
    saved = [(module, "TimeLimit", module.TimeLimit) for module in modules if hasattr(module, "TimeLimit")]
    yield
    for module, name, value in saved:
        setattr(module, name, value)


TINY = ["-params", "n_envs:2", "n_episodes:4", "--num-threads", "1", "--verbose", "0"]
ZOO = [sys.executable, "-m", "sb3_bonn.cli", "zoo"]
ACQUISITION = "sb3_bonn.common.vec_env.AcquisitionVecEnv"  # the acquisition step, around the zoo's VecEnv


def _manager(algo: str, env_id: str, tmp_path: Path, **kwargs: Any) -> Any:
    from sb3_bonn.zoo.plugin import ExperimentManager

    return ExperimentManager(argparse.Namespace(), algo, env_id, str(tmp_path / "logs"), **kwargs)


def test_zoo_train_writes_its_layout_and_enjoy_and_plot_train_read_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    logs = tmp_path / "logs"
    # One evaluation, at 400 steps (200 calls of the 2 environments), of 3 episodes on seed 0.
    main(["zoo", "train", "--algo", "bonn", "--env", "CartPole-v0", "-n", "600", "--eval-freq", "400",
          "--eval-episodes", "3", "--save-freq", "400", "--seed", "0", "-f", str(logs), *TINY])  # fmt: skip
    run = logs / "bonn" / "CartPole-v0_1"
    # CartPole's batched form under one VecMonitor: one monitor file for both copies.
    assert {"CartPole-v0.zip", "best_model.zip", "evaluations.npz", "0.monitor.csv",
            "rl_model_400_steps.zip"} <= {p.name for p in run.iterdir()}  # fmt: skip
    assert [p.name for p in run.glob("*.monitor.csv")] == ["0.monitor.csv"]
    config = yaml.load((run / "CartPole-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader)
    # The file's entry resolved for lambda 0.5, epsilon 0 as sb3-bonn train resolves it: its variants'
    # held rate and budget; the cost in the acquisition step.
    expected = apply_variants(read_entry("bonn", "CartPole-v0"), epsilon=0.0, acquisition_cost=0.5)
    assert (config["learning_rate"], config["n_timesteps"]) == (expected["learning_rate"], expected["n_timesteps"])
    assert "_from_" in config["learning_rate"]  # the project's held schedule, which the zoo does not know
    assert config["vec_env_wrapper"] == [{ACQUISITION: {"acquisition_cost": 0.5, "low_level": None}}]
    assert "env_wrapper" not in config
    assert (config["n_envs"], config["n_episodes"]) == (2, 4)  # -params over the file
    model = BONN.load(run / "CartPole-v0.zip")
    assert model.num_timesteps >= 600
    assert model.learning_rate(0.6) == pytest.approx(parse_schedule(expected["learning_rate"])(1.0))  # still held

    # The evaluation is the task reward (CartPole: the episode's length), not r - lambda * sigma,
    # and evaluate() on the model saved at that evaluation, seed 0, finds the same episodes.
    evaluations = np.load(run / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [400]
    rewards = evaluations["results"][0]
    assert rewards.tolist() == evaluations["ep_lengths"][0].tolist()
    best = BONN.load(run / "best_model.zip")
    result = evaluate(best, "CartPole-v0", n_eval_episodes=3, deterministic=True, n_envs=1, seed=0)
    assert (result["reward_mean"], result["reward_std"]) == pytest.approx((rewards.mean(), rewards.std()))
    assert result["length_mean"] == pytest.approx(evaluations["ep_lengths"][0].mean())

    states: list[Any] = []
    predict = BONN.predict

    def recording(self: BONN, obs: Any, state: Any = None, episode_start: Any = None, deterministic: bool = False) -> Any:
        actions, new_state = predict(self, obs, state, episode_start, deterministic)
        states.append((state, new_state))
        return actions, new_state

    monkeypatch.setattr(BONN, "predict", recording)
    capsys.readouterr()
    main(["zoo", "enjoy", "--algo", "bonn", "--env", "CartPole-v0", "-f", str(logs), "--no-render", "-n", "60"])
    out = capsys.readouterr().out
    assert "Episodes" in out
    assert "Mean reward" in out
    # Each step goes on from the recurrent state the previous one returned.
    assert len(states) == 60
    assert states[0][0] is None
    assert all(states[i][0] is states[i - 1][1] for i in range(1, 60))

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    main(["zoo", "plot_train", "--algo", "bonn", "--env", "CartPole-v0", "-f", str(logs), "-w", "1"])
    (line,) = plt.gca().lines
    monitored = sum(len(f.read_text().splitlines()) - 2 for f in run.glob("*.monitor.csv"))
    assert len(line.get_xdata()) == monitored > 0
    plt.close("all")


def test_the_entry_is_resolved_for_the_setting_before_the_zoo_sees_it(tmp_path: Path) -> None:
    from rl_zoo3.utils import SimpleLinearSchedule

    # lambda 1 with action noise on CartPole: the variants' budget and warm-up, the noise
    # under the acquisition wrapper, -params over everything.
    manager = _manager("bonn", "CartPole-v0", tmp_path, hyperparams={"epsilon": 0.25, "acquisition_cost": 1.0, "gamma": 0.9})
    params, saved = manager.read_hyperparameters()
    assert (params["n_timesteps"], params["cost_warmup"], params["gamma"]) == (4.5e6, 0.5, 0.9)
    assert params["policy_kwargs"] == {"n_x": 5, "n_y": 5, "n_gru": 10, "option_model": "gru"}
    assert params["env_wrapper"] == [{"sb3_bonn.ActionNoiseWrapper": {"epsilon": 0.25}}]
    assert params["vec_env_wrapper"] == [{ACQUISITION: {"acquisition_cost": 1.0, "low_level": None}}]
    assert not {"epsilon", "acquisition_cost", "variants", "env_kwargs"} & set(saved)
    # An epsilon in --env-kwargs is the setting's as well, and CartPole, which has no such keyword, is not given it.
    noisy = _manager("bonn", "CartPole-v0", tmp_path, env_kwargs={"epsilon": 0.25})
    params, _ = noisy.read_hyperparameters()
    assert params["env_wrapper"][0] == {"sb3_bonn.ActionNoiseWrapper": {"epsilon": 0.25}}
    assert (noisy.env_kwargs, noisy.eval_env_kwargs, "env_kwargs" in params) == ({}, {}, False)
    # The rooms take epsilon themselves; x = position chooses its variant.
    rooms = _manager("bonn", "Rooms3x3-v0", tmp_path, hyperparams={"low_level": ["position"]}, env_kwargs={"epsilon": 0.25})
    params, _ = rooms.read_hyperparameters()
    assert params["env_kwargs"] == {"epsilon": 0.25}
    assert rooms.eval_env_kwargs == {"epsilon": 0.25}
    assert (params["n_timesteps"], params["cost_warmup"]) == (2.5e7, 0.8)
    assert params["vec_env_wrapper"] == [{ACQUISITION: {"acquisition_cost": 1.0, "low_level": ["position"]}}]
    budget = _manager("bonn", "CartPole-v0", tmp_path, hyperparams={"max_acquisitions": 3})
    params, _ = budget.read_hyperparameters()
    assert params["vec_env_wrapper"][0][ACQUISITION]["max_acquisitions"] == params["max_acquisitions"] == 3
    # Schedules: the zoo's lin_ and constants, the project's held one.
    schedules = manager._preprocess_schedules({"learning_rate": "lin_0.02_from_0.5", "clip_range": 0.2})
    assert isinstance(schedules["learning_rate"], HeldLinearSchedule)
    assert schedules["learning_rate"](0.25) == pytest.approx(0.01)
    assert schedules["clip_range"] == 0.2  # BONN's is a number; PPO's stays the zoo's schedule
    assert isinstance(manager._preprocess_schedules({"learning_rate": "lin_0.02"})["learning_rate"], SimpleLinearSchedule)
    ppo = _manager("ppo", "CartPole-v1", tmp_path)
    assert isinstance(ppo._preprocess_schedules({"clip_range": 0.2})["clip_range"], ConstantSchedule)
    # R-PG observes everything; an entry without n_timesteps or policy gets sb3-bonn train's defaults.
    with pytest.raises(ValueError, match="acquisition_cost and low_level are for BONN"):
        _manager("rpg", "CartPole-v0", tmp_path, hyperparams={"acquisition_cost": 0.5}).read_hyperparameters()
    (tmp_path / "rpg.yml").write_text("CartPole-v1:\n  gamma: 0.9\n")
    params, _ = _manager("rpg", "CartPole-v1", tmp_path, config=str(tmp_path / "rpg.yml")).read_hyperparameters()
    assert params == {"gamma": 0.9, "policy": "GruPolicy", "n_timesteps": 1_000_000}


def test_samplers_give_keywords_the_constructors_take_and_the_converter_the_files_form() -> None:
    import rl_zoo3.hyperparams_opt
    from rl_zoo3.utils import SimpleLinearSchedule

    from sb3_bonn.zoo.plugin import register
    from sb3_bonn.zoo.sampler import convert_params, episode_choices, sample_bonn_params, sample_rpg_params

    fixed = {"learning_rate": 0.01, "lr_schedule": "held_half", "n_episodes": 8, "one_minus_gamma": 0.02, "ent_coef": 1e-3,
             "n_x": 10, "n_y": 16, "n_gru": 32, "option_model": "linear", "gate_ent_coef": 0.01, "cost_warmup": 0.6,
             "cost_delay": 0.4, "n_epochs": 2, "clip_range": 0.2}  # fmt: skip
    trial = optuna.trial.FixedTrial(fixed)
    params = sample_bonn_params(trial, 0, 2, {})
    assert params["learning_rate"](0.25) == pytest.approx(0.005)
    assert params["gamma"] == pytest.approx(0.98)
    model = BONN("BonnPolicy", "CartPole-v0", **params)  # the widest lambda schedule is accepted
    assert (model.policy.n_gru, model.policy.option_model, model.cost_delay) == (32, "linear", 0.4)
    assert (model.n_epochs, model.clip_range) == (2, 0.2)  # the fast path's, sampled since the constructor takes them
    assert convert_params(trial.params)["learning_rate"] == "lin_0.01_from_0.5"
    assert convert_params({**trial.params, "lr_schedule": "constant"})["learning_rate"] == 0.01
    rpg = sample_rpg_params(
        optuna.trial.FixedTrial({"learning_rate": 0.003, "lr_schedule": "linear", "n_episodes": 16, "one_minus_gamma": 0.01,
                                 "ent_coef": 1e-4, "n_repr": 8, "n_gru": 16, "n_epochs": 1,
                                 "clip_range": 0.1}), 0, 2, {},
    )  # fmt: skip
    assert RPG("GruPolicy", "CartPole-v0", **rpg).policy.n_gru == 16
    # Continuous actions (the zoo's n_actions > 0): the Gaussian actor's initial spread is sampled too.
    continuous = sample_bonn_params(optuna.trial.FixedTrial({**fixed, "log_std_init": -1.0}), 2, 2, {})
    assert BONN("BonnPolicy", "Pendulum-v1", **continuous).policy.log_std.tolist() == [-1.0]
    assert convert_params({**fixed, "log_std_init": -1.0})["policy_kwargs"]["log_std_init"] == -1.0
    assert isinstance(rpg["learning_rate"], SimpleLinearSchedule)
    register()
    assert rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER["bonn"] is convert_params
    # No batch smaller than the environments, whose extra copies would step unrecorded.
    assert (episode_choices(2), episode_choices(128), episode_choices(100)) == (
        [8, 16, 32, 64, 128, 256], [128, 256], [128, 256])  # fmt: skip


def test_optimize_on_two_processes_sharing_one_journal(tmp_path: Path) -> None:
    journal = tmp_path / "study.log"
    command = [*ZOO, "train", "--algo", "bonn", "--env", "CartPole-v0", "-optimize", "--n-trials", "1",
               "--storage", str(journal), "--study-name", "bonn-cartpole", "-n", "300", "--n-evaluations", "1",
               "--eval-episodes", "3", "-f", str(tmp_path / "logs"), "--no-optim-plots", "--num-threads", "1",
               "-params", "n_envs:2"]  # fmt: skip
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    workers = [
        subprocess.Popen([*command, "--seed", str(s)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        for s in (1, 2)
    ]
    outputs = [w.communicate(timeout=900)[0] for w in workers]
    assert [w.returncode for w in workers] == [0, 0], outputs
    study = optuna.load_study(
        study_name="bonn-cartpole",
        storage=optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(journal))),
    )
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == 2
    for trial in complete:
        attrs = trial.user_attrs
        # The objective is the budgeted return of the last evaluation, its parts beside it.
        assert trial.value == pytest.approx(attrs["task_reward"] - 0.5 * attrs["acquisitions"])
        assert 0.0 <= attrs["obs_fraction"] <= 1.0
        assert attrs["task_reward"] > 0
    for out in outputs:
        assert "Best trial:" in out
        assert "task_reward:" in out
    # The zoo's report of the study (both processes name it by the second they end in, so one or two files).
    reports = sorted((tmp_path / "logs" / "bonn").glob("report_CartPole-v0_*.csv"))
    assert reports
    assert "user_attrs_task_reward" in reports[-1].read_text().splitlines()[0]


def test_a_plain_rl_zoo3_train_after_the_pth_line(tmp_path: Path) -> None:
    from sb3_bonn.zoo.plugin import PTH_LINE

    # What the .pth line does at start-up in `python -m rl_zoo3.train ...`, then the module run as that command runs it.
    code = (
        "import runpy, sys\n"
        "sys.orig_argv = [sys.executable, '-m', 'rl_zoo3.train']\n"
        f"exec({PTH_LINE!r})\n"
        "sys.argv = ['train', '--algo', 'rpg', '--env', 'CartPole-v1', '-n', '200', '--eval-freq', '-1',"
        f" '-f', {str(tmp_path)!r}, '-params', 'n_envs:2', 'n_episodes:2', '--verbose', '0']\n"
        "runpy.run_module('rl_zoo3.train', run_name='__main__')\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    model = RPG.load(tmp_path / "rpg" / "CartPole-v1_1" / "CartPole-v1.zip")
    assert model.n_episodes == 2
    # Without rl_zoo3 in the command the line does nothing (and imports nothing).
    quiet = subprocess.run([sys.executable, "-c", f"exec({PTH_LINE!r}); import sys; print('sb3_bonn' in sys.modules)"],
                           check=True, capture_output=True, text=True)  # fmt: skip
    assert quiet.stdout.strip() == "False"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "--algo", "bonnn", "--env", "CartPole-v0"], "invalid choice: 'bonnn'"),
        (["train", "--algo", "bonn", "--env", "CartPol-v0"], "Environment `CartPol` doesn't exist"),
        (["enjoy", "--algo", "bonn", "--env", "CartPol-v0"], "Environment `CartPol` doesn't exist"),
        (["train", "--algo", "bonn", "--env", "CartPole-v0", "-optimize", "--storage", "{tmp}/bad.log"],
         "is not an Optuna journal file"),
        (["train", "--algo", "bonn", "--env", "CartPole-v0", "-optimize", "--storage", "nodb://x"],
         "is not a database URL Optuna can open"),
    ],
)  # fmt: skip
def test_bad_input_is_a_clear_error(argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.log").write_text("this is not a journal\n")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    with pytest.raises(SystemExit) as exit_info:
        main(["zoo", *argv, "-f", str(tmp_path / "logs")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "logs" / "bonn").exists() or not any((tmp_path / "logs" / "bonn").glob("*/*.zip"))


def test_a_sampled_setting_the_constructor_refuses_is_said_before_the_trial_trains(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import rl_zoo3.hyperparams_opt

    from sb3_bonn.zoo.plugin import register

    register()

    def too_far(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict[str, Any]) -> dict[str, Any]:
        return {"gamma": trial.suggest_float("gamma", 1.5, 2.0)}

    monkeypatch.setitem(rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER, "bonn", too_far)
    learned: list[int] = []
    monkeypatch.setattr(BONN, "learn", lambda self, *a, **k: learned.append(1))
    with pytest.raises(SystemExit):
        main(["zoo", "train", "--algo", "bonn", "--env", "CartPole-v0", "-optimize", "--n-trials", "1", "-n", "200",
              "-f", str(tmp_path), "--no-optim-plots", *TINY])  # fmt: skip
    err = capsys.readouterr().err
    assert "trial 0: BONN refuses the sampled hyperparameters {'gamma': " in err
    assert "gamma must be in (0, 1]" in err
    assert learned == []


def test_the_zoo_trains_on_the_batched_environments_where_there_are_some(tmp_path: Path) -> None:
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_bonn.common.vec_env import AcquisitionVecEnv, GymnasiumVecEnv

    def training_env(env_id: str, **kwargs: Any) -> AcquisitionVecEnv:
        manager = _manager("bonn", env_id, tmp_path, **kwargs)
        params, _ = manager.read_hyperparameters()
        _, manager.env_wrapper, _, manager.vec_env_wrapper = manager._preprocess_hyperparams(params)
        env = manager.create_envs(3, no_log=True)
        assert isinstance(env, AcquisitionVecEnv)
        assert env.num_envs == 3
        return env

    # CartPole's batched form, seeded as make_vec_env seeds its copies: copy 1 starts as a single
    # CartPole seeded 7 + 1 does.
    env = training_env("CartPole-v0", seed=7)
    assert isinstance(env.venv.venv, GymnasiumVecEnv)
    import gymnasium as gym

    first = env.reset()["y"]
    assert first[1] == pytest.approx(gym.make("CartPole-v0").reset(seed=8)[0])
    # A wrapper of single environments (CartPole's action noise) or no batched form keeps the zoo's DummyVecEnv.
    assert isinstance(training_env("CartPole-v0", hyperparams={"epsilon": 0.25}).venv, DummyVecEnv)
    assert isinstance(training_env("LunarLander-v3").venv, DummyVecEnv)
