"""The structure targets of issue 31, measured with ``ast`` on the package's source:

* no import cycle between subpackages or between files, imports inside functions included (``if TYPE_CHECKING``
  blocks excluded: annotations only), as ``pkg_cycles.py demo_rl --all`` and ``--all --files`` count them;
* the vehicle names as string literals only where a vehicle is defined;
* no function over 100 lines, ``def`` to its last line, beyond the named ones still to split.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "demo_rl"

VEHICLE_MODULES = {"vehicles.py", "envs/car.py", "envs/drone.py", "drivers/car.py", "drivers/drone.py"}
"""Where "car" and "drone" may be string literals: the vehicle table and each vehicle's env and driver class."""


def _sources() -> Iterator[tuple[str, str, ast.Module]]:
    """``(module name, path relative to demo_rl/, tree)`` of every source file."""
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts[:-1]) if rel.name == "__init__" else list(rel.parts)
        yield ".".join(parts), path.relative_to(PACKAGE).as_posix(), ast.parse(path.read_text(encoding="utf-8"))


MODULES = {name for name, _, _ in _sources()}


def _imported(module: str, is_package: bool, tree: ast.Module) -> set[str]:
    """Modules of demo_rl that ``module`` imports anywhere (functions included) outside ``TYPE_CHECKING``."""
    skip: set[int] = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for n in ast.walk(node)}
    found: set[str] = set()
    for n in ast.walk(tree):
        if id(n) in skip:
            continue
        if isinstance(n, ast.Import):
            found |= {a.name for a in n.names}
        elif isinstance(n, ast.ImportFrom):
            if n.level:
                base = module.split(".")[: len(module.split(".")) - n.level + int(is_package)]
                found.add(".".join(base + ([n.module] if n.module else [])))
                continue
            subs = {f"{n.module}.{a.name}" for a in n.names}
            found |= subs & MODULES  # ``from demo_rl.x import module``: that module (as pkg_cycles.py counts)
            if subs - MODULES:  # ``from demo_rl.x import name``: x itself
                found.add(n.module or "")
    return {m for m in found if m.split(".")[0] == "demo_rl"}


def _owner(module: str, files: bool) -> str | None:
    """The unit ``module`` belongs to: its subpackage, or (``files``) the deepest module of demo_rl it names."""
    parts = module.split(".")
    if not files:
        return parts[1] if len(parts) > 1 else None
    while parts and ".".join(parts) not in MODULES:
        parts.pop()
    return ".".join(parts) if len(parts) > 1 else None


def _cycles(files: bool) -> set[tuple[str, ...]]:
    """The strongly connected components of more than one unit in the import graph."""
    edges: dict[str, set[str]] = {}
    for module, rel, tree in _sources():
        src = _owner(module, files)
        if src is None:
            continue
        for target in _imported(module, rel.endswith("__init__.py"), tree):
            dst = _owner(target, files)
            if dst is not None and dst != src:
                edges.setdefault(src, set()).add(dst)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: set[tuple[str, ...]] = set()

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = [stack.pop()]
            while comp[-1] != v:
                comp.append(stack.pop())
            if len(comp) > 1:
                out.add(tuple(sorted(comp)))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    assert "envs" in edges or "demo_rl.envs.base" in edges  # the graph was read
    return out


def test_no_import_cycle_between_subpackages_even_inside_functions() -> None:
    assert _cycles(files=False) == set()


def test_no_import_cycle_between_files_even_inside_functions() -> None:
    assert _cycles(files=True) == set()


def _is_docstring(node: ast.AST, parents: dict[int, ast.AST]) -> bool:
    parent = parents.get(id(node))
    return isinstance(parent, ast.Expr)  # a bare string statement: a docstring of a module, class, def or field


def test_vehicle_names_are_literals_only_where_a_vehicle_is_defined() -> None:
    found: set[str] = set()
    for _, rel, tree in _sources():
        parents = {id(c): p for p in ast.walk(tree) for c in ast.iter_child_nodes(p)}
        for n in ast.walk(tree):
            if isinstance(n, ast.Constant) and n.value in ("car", "drone") and not _is_docstring(n, parents):
                found.add(rel)
    assert found <= VEHICLE_MODULES and len(found) <= 6, sorted(found - VEHICLE_MODULES)
    assert "vehicles.py" in found  # the count was made


def test_no_function_is_over_100_lines() -> None:
    """No function in demo_rl/ is over 100 lines, counted from its ``def`` to its last line."""
    lengths = {
        f"{rel}:{n.name}": (n.end_lineno or n.lineno) - n.lineno + 1
        for _, rel, tree in _sources()
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
    }
    assert len(lengths) > 1000 and max(lengths.values()) > 50  # the count was made
    assert sorted(name for name, n in lengths.items() if n > 100) == []
