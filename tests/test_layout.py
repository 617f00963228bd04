"""The package's shape: subpackages import one way, and the knobs that were removed stay removed."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "demo_rl"
REMOVED = (
    "previous_action",
    "label_gain",
    "expert_reactive",
    "reactive_recovery",
    "expert_settings",
    "collision_penalty",
)


def _unit(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "demo_rl" else None


def _module_level_imports(path: Path) -> set[str]:
    """Subpackages imported at module level (``if TYPE_CHECKING`` blocks excluded; imports inside functions are
    deferred and may go either way)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        nodes: list[ast.stmt] = [node] if isinstance(node, (ast.Import, ast.ImportFrom)) else []
        if isinstance(node, (ast.If, ast.Try)):
            nodes = [n for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))]
        for n in nodes:
            assert isinstance(n, (ast.Import, ast.ImportFrom))
            names = [a.name for a in n.names] if isinstance(n, ast.Import) else [n.module or ""]
            found |= {u for u in map(_unit, names) if u}
    return found


def _graph() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        unit = _unit(".".join(rel.parts))
        if unit is None or unit == "__init__":
            continue
        edges.setdefault(unit, set()).update(u for u in _module_level_imports(path) if u != unit)
    return edges


def test_no_two_subpackages_import_each_other() -> None:
    edges = _graph()

    def reaches(a: str, b: str) -> bool:
        seen, todo = set(), [a]
        while todo:
            x = todo.pop()
            if x == b:
                return True
            if x not in seen:
                seen.add(x)
                todo.extend(edges.get(x, ()))
        return False

    cycles = sorted({tuple(sorted((a, b))) for a in edges for b in edges[a] if reaches(b, a)})
    assert not cycles, f"import cycles between subpackages: {cycles}"
    assert "envs" in edges and "maps" not in edges.get("planning", set())  # the graph was read


def test_the_removed_knobs_do_not_come_back() -> None:
    hits = [
        f"{p.relative_to(PACKAGE.parent)}: {name}"
        for p in PACKAGE.rglob("*.py")
        for name in REMOVED
        if name in p.read_text(encoding="utf-8")
    ]
    assert not hits


def test_modules_stay_small() -> None:
    sizes = {p.relative_to(PACKAGE.parent).as_posix(): len(p.read_text().splitlines()) for p in PACKAGE.rglob("*.py")}
    assert max(sizes.values()) <= 600, sorted(sizes.items(), key=lambda kv: -kv[1])[:3]
