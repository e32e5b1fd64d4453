import io

import pytest

from sb3_bonn import BONN
from sb3_bonn.common.callbacks import ProgressLine, format_seconds


def test_the_progress_line_reports_the_run_and_its_own_rate() -> None:
    stream = io.StringIO()
    progress = ProgressLine("bonn", every=0.0, stream=stream)
    model = BONN("BonnPolicy", "CartPole-v1", n_episodes=4, n_envs=4, seed=0)
    model.learn(300, callback=progress)
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("bonn ")
    assert "time left after the first update" in lines[0]  # no rate yet: no guess
    assert lines[-1].startswith(f"bonn {model.num_timesteps:,}/300 steps  reward ")
    assert " obs " in lines[-1]
    assert lines[-1].endswith(", 0 s left")
    # The rate is the run's since its first update: 200 steps in 10 s, 700 to go.
    progress.first, progress.first_steps, progress.total = 10.0, 100, 1_000
    progress.num_timesteps = 300
    assert progress.time_left(20.0) == pytest.approx(35.0)


def test_format_seconds() -> None:
    assert [format_seconds(s) for s in (42.4, 185, 3725)] == ["42 s", "3 min 05 s", "1 h 02 min"]
