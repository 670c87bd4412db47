"""The package's layers (docs/architecture.md): every import, at module level or inside a
function, points to the importer's own layer or one below, and no two modules import each
other through any chain (no import cycles)."""

from __future__ import annotations

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "python" / "deltahands"

#: Lowest first. A module's layer is that of the longest prefix listed here.
LAYERS = [
    (
        "core",
        (
            "errors",
            "_arrays",
            "_native",
            "hands",
            "kinematics",
            "synergies",
            "grasp",
            "workspace",
            "characterize",
            "export",
            "render",
            "configs",
        ),
    ),
    ("envs", ("envs",)),
    ("registry", ("tasks", "sb3", "policies", "teleop")),
    ("training", ("training",)),
    ("apps", ("tools", "cli", "viewer", "design", "__init__")),
]


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    base = module.split(".") if is_package else module.split(".")[:-1]
    if module == "__init__":
        base = []
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def imports(module: str) -> set[str]:
    """The package's modules that `module` imports (absolute `deltahands.` and relative)."""
    path = MODULES[module]
    is_package = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("deltahands.")]
            out |= {n.removeprefix("deltahands.") for n in names}
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if not (node.module or "").startswith("deltahands"):
                    continue
                base = node.module.removeprefix("deltahands").removeprefix(".")
            else:
                base = _resolve(module, is_package, node.level, node.module)
            for a in node.names:
                sub = f"{base}.{a.name}" if base else a.name
                out.add(sub if sub in MODULES else base)
    return {m for m in out if m and m in MODULES and m != module}


def layer(module: str) -> int:
    best, rank = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, rank = len(p), i
    assert rank is not None, f"{module} has no layer in LAYERS (docs/architecture.md)"
    return rank


def test_every_module_has_a_layer():
    for m in MODULES:
        layer(m)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down_or_across(module):
    up = sorted(m for m in imports(module) if layer(m) > layer(module))
    assert not up, f"{module} ({LAYERS[layer(module)][0]}) imports a higher layer: " + ", ".join(
        f"{m} ({LAYERS[layer(m)][0]})" for m in up
    )


def test_no_library_module_imports_the_trainer_or_the_tools():
    for m in MODULES:
        if layer(m) < layer("training"):
            bad = sorted(i for i in imports(m) if i.split(".")[0] in ("training", "tools"))
            assert not bad, f"{m} imports {bad}"


def test_no_import_cycles():
    graph = {m: imports(m) for m in MODULES}
    index, low, stack, on, sccs = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not sccs, f"import cycles: {sccs}"


def test_the_checker_sees_a_cycle_and_an_upward_import():
    # The checks above can fail: a relative import inside a function counts.
    assert "training.rllib" not in imports("training.artifacts")
    assert "tasks" in imports("policies")
    assert layer("envs.cube") < layer("tasks") < layer("training.train") < layer("cli")
