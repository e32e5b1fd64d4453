"""The ``sb3-bonn`` parser as the command-line page shows it (``sphinx-argparse`` reads it)."""

import argparse

from sb3_bonn.cli import build_parser


def parser() -> argparse.ArgumentParser:
    """
    :func:`sb3_bonn.cli.build_parser` with each epilog's indented blocks (the examples, the rows
    of Table 1) made literal blocks, so that the page keeps their lines as the terminal does.
    """
    top = build_parser()
    todo = [top]
    while todo:
        p = todo.pop()
        if p.epilog:
            p.epilog = p.epilog.replace(":\n\n", "::\n\n")
        for action in p._actions:
            if isinstance(action, argparse._SubParsersAction):
                todo += list(action.choices.values())
    return top
