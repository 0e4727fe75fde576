"""The package's layering, as docs/architecture.md states it: a module imports only modules of
its own layer or of lower ones (function-level imports included), so data flows one way and
there is no import cycle. The few named exceptions say why."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from trip_exp.config import PROJECT_ROOT

PACKAGE = PROJECT_ROOT / "trip_exp"
# Lowest first. The result code (`result_code.py`) is layers 1-7; the rest is plumbing.
LAYERS = (
    ("errors", "progress", "locking", "result_code"),  # leaves: import nothing of ours
    ("config",),
    ("data",),
    ("models",),
    ("training",),
    ("pretraining",),
    ("approaches",),
    ("scoring",),
    ("tracking",),
    ("pipeline",),
    ("report",),
    ("app",),
    ("tools", "__main__"),
)
# (importer, imported): upward imports that are part of the design.
ALLOWED = {
    # Pretraining is a tracked command of its own: it logs its runs and obeys signals.
    ("pretraining", "tracking"),
    ("pretraining", "app"),
}


def layer_of(module: str) -> int:
    top = module.split(".")[0]
    for i, names in enumerate(LAYERS):
        if top in names:
            return i
    raise AssertionError(f"trip_exp.{module} is in no layer of tests/test_layers.py")


def imports(path: Path, package: Path = PACKAGE) -> set[str]:
    """The trip_exp modules a file imports, relative ones resolved, as `a.b` below trip_exp."""
    parts = path.relative_to(package).with_suffix("").parts
    package_name = ".".join(parts[:-1])  # where a relative import starts from
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_name.split(".") if package_name else []
                base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join([*base, node.module] if node.module else base)
            elif node.module and node.module.startswith("trip_exp"):
                target = node.module.removeprefix("trip_exp").lstrip(".")
            else:
                continue
            # `from pkg import mod` imports pkg.mod; `from mod import name`, mod (module_graph
            # walks up to the module); the layer is the top-level name either way.
            found |= {f"{target}.{a.name}".lstrip(".") for a in node.names}
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("trip_exp."):
                    found.add(a.name.removeprefix("trip_exp."))
    return {f for f in found if f}


def violations(files, package: Path = PACKAGE) -> list[str]:
    bad = []
    for path in files:
        mine = ".".join(path.relative_to(package).with_suffix("").parts).removesuffix(".__init__")
        for target in imports(path, package):
            if layer_of(target) > layer_of(mine) and not any(
                (mine.startswith(a), target.startswith(b)) == (True, True) for a, b in ALLOWED
            ):
                bad.append(f"trip_exp.{mine} imports trip_exp.{target}")
    return sorted(bad)


def test_every_module_imports_only_its_layer_or_lower():
    assert violations(sorted(PACKAGE.rglob("*.py"))) == []


def test_an_upward_import_is_caught(tmp_path):
    """A data module importing the report (in a copy of the layout, not the source tree)."""
    bad = tmp_path / "trip_exp" / "data" / "_layer_probe.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("from trip_exp.report.build import main\nfrom ..config import CONF_DIR\n")
    found = violations([bad], tmp_path / "trip_exp")
    assert found == ["trip_exp.data._layer_probe imports trip_exp.report.build.main"]


@pytest.mark.parametrize(
    "top", sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("__"))
)
def test_every_subpackage_has_a_layer(top):
    layer_of(top)


def module_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (a package import is its __init__)."""
    files = {
        ".".join(p.relative_to(PACKAGE).with_suffix("").parts).removesuffix(".__init__"): p
        for p in PACKAGE.rglob("*.py")
    }
    graph = {}
    for name, path in files.items():
        targets = set()
        for target in imports(path):
            while target and target not in files:  # `from pkg.mod import name`: pkg.mod
                target = target.rpartition(".")[0]
            if target and target != name:
                targets.add(target)
        graph[name] = targets
    return graph


def test_no_module_imports_itself_through_others():
    graph, cycles = module_graph(), []

    def visit(node, path, seen):
        for nxt in graph.get(node, ()):
            if nxt == path[0]:
                cycles.append(" -> ".join([*path, nxt]))
            elif nxt not in seen and len(path) < 12:
                seen.add(nxt)
                visit(nxt, [*path, nxt], seen)

    for start in graph:
        visit(start, [start], {start})
    assert not cycles, cycles[:5]


def test_modules_and_functions_stay_short():
    """At most 400 lines a module and 60 a function (its `def` to its last line)."""
    long = []
    for path in PACKAGE.rglob("*.py"):
        text = path.read_text()
        if len(text.splitlines()) > 400:
            long.append(f"{path.relative_to(PACKAGE)}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > 60:
                    long.append(f"{path.relative_to(PACKAGE)}::{node.name}: {lines} lines")
    assert not long, long
