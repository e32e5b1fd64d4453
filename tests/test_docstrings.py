import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = sorted([*ROOT.glob("sb3_bonn/**/*.py"), *ROOT.glob("envs/*.py"), *ROOT.glob("benchmarks/*.py")])


def undocumented_params(source: str) -> list[str]:
    """
    Public functions and methods whose docstring lacks a ``:param`` for one of their parameters
    (a class documents its ``__init__``); a method without a docstring overrides a documented
    one (SB3's and gymnasium's ``step``, ``reset``, ...) and is left out.
    """
    missing = []

    def visit(node: ast.AST, cls: ast.ClassDef | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef) and not child.name.startswith("_"):
                visit(child, child)
            elif isinstance(child, ast.FunctionDef) and (not child.name.startswith("_") or child.name == "__init__"):
                doc = ast.get_docstring(cls if child.name == "__init__" and cls else child)
                if doc is None and cls is not None:
                    continue
                arguments = child.args.posonlyargs + child.args.args + child.args.kwonlyargs
                names = [a.arg for a in arguments if a.arg not in ("self", "cls")]
                lacking = [n for n in names if f":param {n}:" not in (doc or "")]
                if lacking:
                    missing.append(f"{child.name}: {lacking}")

    visit(ast.parse(source), None)
    return missing


def test_the_check_finds_a_missing_param() -> None:
    source = 'def f(a: int, b: int) -> int:\n    """Sum.\n\n    :param a: one.\n    """\n    return a + b\n'
    assert undocumented_params(source) == ["f: ['b']"]


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_public_functions_document_their_params(path: Path) -> None:
    assert undocumented_params(path.read_text()) == []
