"""A live progress line for training: steps, task reward, %obs and a time left measured on the run itself."""

from __future__ import annotations

import sys
import time
from typing import IO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import safe_mean

from sb3_bonn.common.episodic import EpisodicPolicyGradient
from sb3_bonn.common.rollout import obs_fraction


def format_seconds(seconds: float) -> str:
    """``1 h 02 min``, ``3 min 05 s`` or ``42 s``.

    :param seconds: a duration.
    """
    seconds = max(0, round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"
    if seconds >= 60:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds} s"


class ProgressLine(BaseCallback):
    """
    After each update, one line: steps done of the total, the task reward and ``%obs`` of the
    last episodes (the ``rollout/`` statistics), the time so far and the time left, estimated
    from this run's own rate since its first update (the set-up and the first collection, whose
    cost is not the rate's, are left out of it). On a terminal the line is rewritten in place;
    elsewhere (a log file) a line is written every ``every`` seconds.

    :param label: what the run is, in front of the line.
    :param every: seconds between two lines when the output is not a terminal.
    :param stream: where the line goes (standard output by default).
    """

    def __init__(self, label: str = "", every: float = 10.0, stream: IO[str] | None = None) -> None:
        super().__init__()
        self.label, self.every, self.stream = label, every, stream
        self.start = self.first = self.last_line = 0.0
        self.first_steps = 0

    def _on_training_start(self) -> None:
        self.start = time.perf_counter()
        self.first = 0.0
        self.last_line = -float("inf")
        self.total = self.locals["total_timesteps"]

    def time_left(self, now: float) -> float | None:
        """Seconds left at the rate since the first update (``None`` before the second).

        :param now: the time now (``time.perf_counter``).
        """
        done = self.num_timesteps - self.first_steps
        if not self.first or done <= 0:
            return None
        return (now - self.first) / done * max(0, self.total - self.num_timesteps)

    def line(self, now: float) -> str:
        """The progress line as it is now.

        :param now: the time now (``time.perf_counter``).
        """
        model = self.model
        parts = [f"{self.label} " if self.label else "", f"{self.num_timesteps:,}/{self.total:,} steps"]
        if model.ep_info_buffer:
            parts.append(f"  reward {safe_mean([e['r'] for e in model.ep_info_buffer]):.1f}")
        if isinstance(model, EpisodicPolicyGradient) and model.ep_acquisition_buffer:
            acquired, lengths = (np.array(c) for c in zip(*model.ep_acquisition_buffer, strict=True))
            parts.append(f"  obs {100 * obs_fraction(acquired, lengths):.1f}%")
        left = self.time_left(now)
        parts.append(f"  {format_seconds(now - self.start)} so far")
        parts.append(f", {format_seconds(left)} left" if left is not None else ", time left after the first update")
        return "".join(parts)

    def _on_rollout_start(self) -> None:
        # Called before each collection: the previous update is done.
        now = time.perf_counter()
        if self.num_timesteps == 0:
            return
        if not self.first:
            self.first, self.first_steps = now, self.num_timesteps
        stream = self.stream or sys.stdout
        if stream.isatty():
            stream.write("\r" + self.line(now) + "\033[K")
            stream.flush()
        elif now - self.last_line >= self.every:
            stream.write(self.line(now) + "\n")
            stream.flush()
            self.last_line = now

    def _on_training_end(self) -> None:
        stream = self.stream or sys.stdout
        stream.write(("\r" if stream.isatty() else "") + self.line(time.perf_counter()) + "\n")
        stream.flush()

    def _on_step(self) -> bool:
        return True
