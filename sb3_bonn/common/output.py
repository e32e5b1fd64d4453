"""Writing result files: whole, and figures without a display."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_bytes(path: str | Path, data: bytes) -> Path:
    """
    Write ``data`` to ``path`` through a temporary file beside it, renamed into place: a reader
    (or a stopped run) sees the old file or the new one, never half of one. The folder is made
    if it does not exist.

    :param path: the file written.
    :param data: its whole content.
    :return: the path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_json(path: str | Path, record: Any) -> str:
    """
    Write ``record`` to ``path`` as indented JSON (:func:`write_text`), numpy numbers as floats.

    :param path: the file written.
    :param record: what it holds.
    :return: the JSON text, for the script to print.
    """
    text = json.dumps(record, indent=2, default=float)
    write_text(path, text + "\n")
    return text


def write_text(path: str | Path, text: str) -> Path:
    """
    Write ``text`` to ``path`` whole, in UTF-8 (:func:`write_bytes`).

    :param path: the file written.
    :param text: its whole content.
    :return: the path.
    """
    return write_bytes(path, text.encode("utf-8"))


def pyplot() -> Any:
    """
    ``matplotlib.pyplot`` on the file-only Agg backend (the runs have no display); called before
    the work a figure ends, so that a missing matplotlib fails before it, not after.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
