"""Pictures of the grid environments, drawn from their text maps."""

from __future__ import annotations

import numpy as np

COLOURS = {"#": (40, 40, 40), ".": (235, 235, 235), "G": (40, 170, 60), "A": (210, 50, 50)}


def text_to_rgb(text: str, scale: int = 12) -> np.ndarray:
    """An RGB image of a text map (``#`` wall, ``.`` free, ``G`` goal, ``A`` agent), ``scale`` pixels a cell."""
    image = np.array([[COLOURS[ch] for ch in row] for row in text.splitlines()], dtype=np.uint8)
    return np.repeat(np.repeat(image, scale, axis=0), scale, axis=1)
