"""Pictures of the grid environments, drawn from their text maps."""

from __future__ import annotations

import numpy as np

RENDER_MODES = ["rgb_array", "ansi"]
COLOURS = {"#": (40, 40, 40), ".": (235, 235, 235), "G": (40, 170, 60), "A": (210, 50, 50)}


def text_to_rgb(text: str, scale: int = 12) -> np.ndarray:
    """
    An RGB image of a text map (``#`` wall, ``.`` free, ``G`` goal, ``A`` agent), ``scale`` pixels a cell.

    :param text: the map, one line a row.
    :param scale: pixels per cell side.
    """
    image = np.array([[COLOURS[ch] for ch in row] for row in text.splitlines()], dtype=np.uint8)
    return np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)


def check_render_mode(render_mode: str | None) -> str | None:
    """
    Validate the ``render_mode`` of a grid environment.

    :param render_mode: ``None`` or one of ``RENDER_MODES``.
    """
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ValueError(f"render_mode must be one of {RENDER_MODES}, got {render_mode!r}")
    return render_mode
