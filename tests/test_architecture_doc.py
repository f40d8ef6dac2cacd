"""docs/architecture.md names only modules that exist.

Every backticked span that is a project path (`app/session.py`, `hardware/sim/`) or a
dotted name starting with a project package (`states.chart`, `geometry.Pinhole`) must
resolve in the repository: a path to its file or folder, a dotted name to a module or
package, and what follows the module (a class, a function, a constant) to a name defined
at its top level. Paths inside fenced code blocks are checked too. A module renamed or
removed makes this test fail until the document follows.
"""

from __future__ import annotations

import ast
import re
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "architecture.md"
PACKAGES = ("app", "states", "perception", "speech", "hardware", "facedb", "geometry")

_PKG = "|".join(PACKAGES)
_FENCE = re.compile(r"^```.*?^```", re.DOTALL | re.MULTILINE)
_SPAN = re.compile(r"`([^`\n]+)`")
# a whole span that is a path in the repository: dir/…/name.py, or a package's folder pkg/…/
_PATH = re.compile(rf"^(?:[A-Za-z_]\w*/(?:[A-Za-z_]\w*/)*[A-Za-z_]\w*\.py|(?:{_PKG})/(?:\w+/)*)$")
# a path as it appears inside a code block (not a whole span)
_PATH_IN_TEXT = re.compile(rf"(?<![\w./])(?:{_PKG})(?:/[A-Za-z_]\w*)*(?:\.py|/)(?![\w/])")
# a whole span that is a dotted name starting with a project package
_DOTTED = re.compile(rf"^(?:{_PKG})(?:\.[A-Za-z_]\w*)+$")


def references(text: str) -> tuple[set[str], set[str]]:
    """(paths, dotted names) the document names: backticked spans, and paths in code blocks."""
    paths: set[str] = set()
    dotted: set[str] = set()
    for block in _FENCE.findall(text):
        paths.update(_PATH_IN_TEXT.findall(block))
    for span in _SPAN.findall(_FENCE.sub("", text)):
        span = span.strip()
        if _PATH.match(span):
            paths.add(span)
        elif _DOTTED.match(span):
            dotted.add(span)
    return paths, dotted


def module_file(parts: list[str], root: Path = ROOT) -> Path | None:
    """The source file of the module or package `parts`, or None if there is none."""
    base = root.joinpath(*parts)
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


@cache
def top_level_names(path: Path) -> frozenset[str]:
    """Names a module defines or imports at its top level (including under if/try)."""
    names: set[str] = set()

    def visit(body: list[ast.stmt]) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                names.add(node.name)
            elif isinstance(node, ast.Assign):
                for target in node.targets:
                    names.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
            elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
                names.add(node.target.id)
            elif isinstance(node, ast.Import | ast.ImportFrom):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, ast.If | ast.Try):
                visit(node.body)
                visit(node.orelse)
                for handler in getattr(node, "handlers", []):
                    visit(handler.body)

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    return frozenset(names)


def path_problem(path: str, root: Path = ROOT) -> str | None:
    """Why `path` (pkg/…/x.py or pkg/…/) does not exist, or None when it does."""
    target = root / path
    if path.endswith("/"):
        return None if target.is_dir() else f"{path}: no such folder"
    return None if target.is_file() else f"{path}: no such file"


def dotted_problem(name: str, root: Path = ROOT) -> str | None:
    """Why `name` (pkg.module[.attribute]) does not resolve, or None when it does."""
    parts = name.split(".")
    for end in range(len(parts), 0, -1):
        source = module_file(parts[:end], root)
        if source is None:
            continue
        rest = parts[end:]
        if not rest or rest[0] in top_level_names(source):
            return None
        module = ".".join(parts[:end])
        return f"{name}: {module} has no {rest[0]} (nor a module {module}.{rest[0]})"
    return f"{name}: no such module"


def test_every_module_the_document_names_exists():
    paths, dotted = references(DOC.read_text(encoding="utf-8"))
    # A regex that found nothing would pass vacuously: the document names dozens.
    assert len(paths) >= 40, sorted(paths)
    problems = [p for p in map(path_problem, sorted(paths)) if p]
    problems += [p for p in map(dotted_problem, sorted(dotted)) if p]
    assert not problems, "docs/architecture.md names what is not there:\n" + "\n".join(problems)


def test_the_document_covers_every_layer():
    paths, _ = references(DOC.read_text(encoding="utf-8"))
    for package in PACKAGES:
        assert f"{package}/" in paths, f"docs/architecture.md does not describe {package}/"


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("see `perception/no_tracker.py`", "perception/no_tracker.py: no such file"),
        ("see `benchmarks/bench_gone.py`", "benchmarks/bench_gone.py: no such file"),
        ("see `hardware/nosim/`", "hardware/nosim/: no such folder"),
        ("```\n  -> app/gone.py here\n```", "app/gone.py: no such file"),
        ("see `states.nowhere`", "states.nowhere: states has no nowhere"),
        ("see `states.chart.NoChart`", "states.chart.NoChart: states.chart has no NoChart"),
    ],
)
def test_a_missing_module_is_reported(text, problem):
    paths, dotted = references(text)
    problems = [p for p in map(path_problem, sorted(paths)) if p]
    problems += [p for p in map(dotted_problem, sorted(dotted)) if p]
    assert len(problems) == 1 and problems[0].startswith(problem), problems


def test_what_is_not_a_module_is_left_alone():
    text = (
        '`eva run --sim`, `[speech] engine`, `speech.engine = "whisper"`, `Box`, '
        "`../shared/ARCHITECTURE.md`, `eva.toml`, `app.session.Session.deliver`"
    )
    paths, dotted = references(text)
    assert paths == set()
    assert dotted == {"app.session.Session.deliver"}
    assert dotted_problem("app.session.Session.deliver") is None
