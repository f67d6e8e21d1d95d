"""The folders are the import graph: every import runs down the layers, and there is no cycle."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Lowest first; a module may import its own layer and the layers below it.
LAYERS = [
    ("firewarp.device", "firewarp.jsonl", "firewarp.yamlio", "firewarp.parallel", "firewarp.kernels",
     "firewarp.assets", "firewarp.generated"),
    ("firewarp.robot", "firewarp.scene"),
    ("firewarp.upload", "firewarp.collision"),
    ("firewarp.planning",),
    ("firewarp.datasets",),
    ("firewarp.fire",),
    ("firewarp.query",),
    ("firewarp.bench",),
    ("firewarp.viz",),
    ("firewarp.cli", "firewarp.__main__"),
]


def _modules() -> dict[str, Path]:
    """Every module of the installed package layout: firewarp/ and kernels/ (as firewarp.kernels)."""
    found = {}
    for base, package in ((ROOT / "firewarp", "firewarp"), (ROOT / "kernels", "firewarp.kernels")):
        for path in base.rglob("*.py"):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """firewarp modules imported anywhere in the file (function-local imports included)."""
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_package else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            targets = [prefix] + [f"{prefix}.{a.name}" for a in node.names]
        else:
            continue
        for target in targets:
            while target and target not in modules:
                target = target.rpartition(".")[0]
            if target and target != name and target != "firewarp":
                out.add(target)
    return out


def _layer(module: str) -> int:
    for rank, prefixes in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return rank
    raise AssertionError(f"{module} belongs to no layer: add it to LAYERS")


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items() if name != "firewarp"}


def test_every_import_runs_down_the_layers():
    upward = [f"{a} (layer {_layer(a)}) imports {b} (layer {_layer(b)})"
              for a, targets in _graph().items() for b in sorted(targets) if _layer(b) > _layer(a)]
    assert not upward, "imports up a layer:\n" + "\n".join(upward)


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_click_only_in_the_cli():
    holders = sorted(name for name, path in _modules().items()
                     if not name.startswith("firewarp.cli") and "import click" in path.read_text())
    assert not holders, f"click code outside firewarp.cli: {holders}"


def test_the_checker_detects_an_upward_import(tmp_path):
    """The walk is not vacuous: a planning module importing the CLI is reported."""
    fake = tmp_path / "bad.py"
    fake.write_text("from ..cli import main\n")
    modules = {**_modules(), "firewarp.planning.bad": fake}
    assert _imports("firewarp.planning.bad", fake, modules) == {"firewarp.cli"}
    assert _layer("firewarp.cli") > _layer("firewarp.planning")
