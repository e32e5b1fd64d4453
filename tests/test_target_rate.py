"""A target acquisition rate instead of a price: the Lagrange multiplier and BONN with it."""

import itertools

import pytest

from sb3_bonn import BONN
from sb3_bonn.cli import main
from sb3_bonn.common.lagrangian import PIDLagrangian


def test_the_pid_lagrangian_by_hand() -> None:
    pid = PIDLagrangian(0.1, ki=0.5, kp=2.0, kd=1.0)
    # Over the target: the integral grows and the proportional term adds at once.
    assert pid.update(0.3) == pytest.approx(2.0 * 0.2 + 0.5 * 0.2)
    # A rise of the rate adds the derivative term.
    assert pid.update(0.4) == pytest.approx(2.0 * 0.3 + (0.1 + 0.15) + 1.0 * 0.1)
    # Under the target: the integral falls, never below 0, nor does lambda.
    assert pid.update(0.0) == pytest.approx(max(0.0, 2.0 * -0.1 + 0.2))
    for _ in range(10):
        value = pid.update(0.0)
    assert pid.integral == 0.0
    assert value == 0.0


def test_the_equality_multiplier_turns_negative_under_its_target() -> None:
    pid = PIDLagrangian(0.1, ki=0.5, kp=2.0, equality=True)
    assert pid.update(0.3) == pytest.approx(2.0 * 0.2 + 0.5 * 0.2)
    # Under the target the price falls through 0: acquiring pays until the rate is back at 0.1.
    assert pid.update(0.0) == pytest.approx(2.0 * -0.1 + (0.1 - 0.05))
    assert pid.integral == pytest.approx(0.05)
    assert pid.update(0.0) == pytest.approx(2.0 * -0.1 + 0.0)
    assert pid.update(0.0) == pytest.approx(2.0 * -0.1 - 0.05)
    with pytest.raises(TypeError, match="equality must be True or False"):
        PIDLagrangian(0.1, equality="yes")  # type: ignore[arg-type]


def test_bonn_raises_lambda_while_it_acquires_over_its_target() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", n_episodes=8, n_envs=8, seed=0, target_obs_rate=0.05,
                 lagrangian_kwargs={"ki": 0.5, "kp": 0.0, "initial": 0.0})  # fmt: skip
    costs, rates = [], []
    train = model.train

    def record() -> None:
        train()
        costs.append(model.logger.name_to_value["train/acquisition_cost"])
        rates.append(model.lagrangian.previous)

    model.train = record
    model.learn(3000)
    # An untrained gate acquires half the time: the price starts at 0 and climbs by ki * (rate - target).
    assert costs[0] == 0.0
    assert all(b > a for a, b in itertools.pairwise(costs))
    assert costs[1] == pytest.approx(0.5 * (rates[0] - 0.05))
    assert costs[2] == pytest.approx(0.5 * (rates[0] + rates[1] - 0.1))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"target_obs_rate": 0.0}, r"in \(0, 1\]"),
        ({"target_obs_rate": 1.5}, r"in \(0, 1\]"),
        ({"target_obs_rate": 0.1, "cost_warmup": 0.5}, "no cost_warmup"),
        ({"target_obs_rate": 0.1, "cost_delay": 0.5, "cost_warmup": 0.5}, "no cost_warmup"),
        ({"target_obs_rate": 0.1, "lagrangian_kwargs": {"ki": -1.0}}, "ki must be"),
    ],
)
def test_bad_targets_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BONN("BonnPolicy", "CartPole-v1", **kwargs)


def test_the_command_line_takes_a_target_over_the_files_schedule(capsys: pytest.CaptureFixture[str]) -> None:
    main(["train", "--algo", "bonn", "--env", "Rooms2x2-v0", "--target-obs-rate", "0.2", "--timesteps", "500",
          "--set", "n_episodes=4", "--eval-episodes", "0"])  # fmt: skip
    assert "trained bonn on Rooms2x2-v0" in capsys.readouterr().out


def test_the_multiplier_is_saved_and_loaded_with_the_model(tmp_path) -> None:
    model = BONN("BonnPolicy", "CartPole-v1", n_episodes=4, n_envs=4, seed=0, target_obs_rate=0.1, acquisition_cost=0.2)
    assert model.lagrangian.value == 0.2  # the price starts from the environment's lambda
    model.learn(600)
    assert model.lagrangian.value > 0
    model.save(tmp_path / "m.zip")
    loaded = BONN.load(tmp_path / "m.zip")
    assert (loaded.lagrangian.value, loaded.lagrangian.integral, loaded.lagrangian.target) == (
        model.lagrangian.value, model.lagrangian.integral, 0.1)  # fmt: skip


def test_the_multiplier_waits_out_the_delay() -> None:
    model = BONN("BonnPolicy", "CartPole-v1", n_episodes=4, n_envs=4, seed=0, target_obs_rate=0.05, cost_delay=0.5,
                 lagrangian_kwargs={"ki": 0.05})  # fmt: skip
    costs = []
    train = model.train

    def record() -> None:
        train()
        costs.append((1 - model._current_progress_remaining, model.logger.name_to_value["train/acquisition_cost"]))

    model.train = record
    model.learn(2000)
    assert all(cost == 0.0 for progress, cost in costs if progress < 0.5)
    assert costs[-1][1] > 0.0
