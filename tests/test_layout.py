"""The package layout: every module belongs to one stage of the data flow, and a module
imports only from its own stage or the stages before it (never after), with no import
cycle between modules, counting imports inside functions too."""

from __future__ import annotations

import ast
import importlib.metadata
from pathlib import Path

import pytest

import ilc_cosim

PACKAGE = Path(ilc_cosim.__file__).parent

#: stages in data-flow order; a module may import its own stage and earlier ones
STAGES = (
    ("exceptions", "atomic"),
    ("reference",),
    ("model",),
    ("export",),
    ("plants",),
    ("learning",),
    ("config", "config_writer"),
    ("master",),
    ("results",),
    ("analysis",),
    ("sweep",),
    ("report",),
    ("cli", "cli_parser", "cli_output", "__init__"),
)
RANK = {name: i for i, names in enumerate(STAGES) for name in names}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _imports(path: Path) -> set[str]:
    """Every ``ilc_cosim`` module ``path`` imports (module level and inside functions)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("ilc_cosim")}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.startswith("ilc_cosim"):
                found.add(node.module)
    return found


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in sorted(PACKAGE.rglob("*.py"))}


def test_every_module_has_a_stage() -> None:
    unknown = sorted({_stage(m) for m in _graph()} - set(RANK))
    assert not unknown, f"modules outside every stage: {unknown} (add them to STAGES)"


def test_no_module_imports_a_later_stage() -> None:
    bad = []
    for module, targets in _graph().items():
        for target in targets:
            if target == "ilc_cosim":
                bad.append(f"{module} imports the package root (import the stage instead)")
            elif RANK[_stage(target)] > RANK[_stage(module)]:
                bad.append(f"{module} ({_stage(module)}) imports {target} ({_stage(target)})")
    assert not bad, "imports against the data flow:\n" + "\n".join(sorted(bad))


def test_no_import_cycles() -> None:
    graph = _graph()
    # a package's __init__ re-exporting its own modules is not a cycle of design
    edges = {m: {t for t in ts if t in graph and not (m == _parent(t))} for m, ts in graph.items()}
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node, [])
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def _parent(module: str) -> str:
    return module.rsplit(".", 1)[0]


def test_the_check_catches_a_back_import(tmp_path: Path) -> None:
    """The AST walk sees an import inside a function (the form a back import hides in)."""
    path = tmp_path / "m.py"
    path.write_text("def f():\n    from ilc_cosim.report import write_report\n")
    assert _imports(path) == {"ilc_cosim.report"}
    assert RANK["report"] > RANK["master"]


@pytest.mark.parametrize("name", sorted(ilc_cosim._PUBLIC))
def test_public_api_resolves(name: str) -> None:
    assert getattr(ilc_cosim, name) is not None


def test_version_matches_metadata() -> None:
    assert importlib.metadata.version("ilc-cosim") == ilc_cosim.__version__
