"""The package's layering, as docs/architecture.md states it: a module imports only modules of
its own layer or of lower ones (function-level imports and literal `import_module` calls
included), so data flows one way and there is no import cycle. The few named exceptions say
why. The layer order and the exceptions are also written in the doc; the test reads both there
and fails when they drift apart from the ones below."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from trip_exp.config import PROJECT_ROOT

PACKAGE = PROJECT_ROOT / "trip_exp"
DOC = PROJECT_ROOT / "docs" / "architecture.md"
# Lowest first. Result code is config..pipeline; tracking and above is plumbing.
LAYERS = (
    ("errors", "progress", "locking", "result_code", "kernels", "__init__"),  # leaves
    ("config",),
    ("data",),
    ("models",),
    ("training",),
    ("approaches",),
    ("scoring",),
    ("pretraining",),  # above approaches: how a net is pretrained comes from its entry
    ("pipeline",),
    ("tracking",),
    ("report",),
    ("app",),
    ("tools", "__main__"),
)
# (importer, imported) top-level subpackages: upward imports that are part of the design.
ALLOWED = {
    # Pretraining is a tracked command of its own: it logs its runs and obeys signals.
    ("pretraining", "tracking"),
    ("pretraining", "app"),
}


def top(module: str) -> str:
    """The top-level subpackage (`a` of `a.b.c`): layers and exceptions name only these, and
    are compared whole, never as prefixes (`approaches` is not `app`)."""
    return module.split(".")[0]


def layer_of(module: str) -> int:
    for i, names in enumerate(LAYERS):
        if top(module) in names:
            return i
    raise AssertionError(f"trip_exp.{module} is in no layer of tests/test_layers.py")


def module_name(path: Path, package: Path = PACKAGE) -> str:
    return ".".join(path.relative_to(package).with_suffix("").parts).removesuffix(".__init__")


def below_trip_exp(name: str) -> str | None:
    """`a.b` for `trip_exp.a.b`, "" for `trip_exp`, None for anything else."""
    if name == "trip_exp" or name.startswith("trip_exp."):
        return name.removeprefix("trip_exp").lstrip(".")
    return None


def relative(level: int, base: str, rest: str | None) -> str:
    """What `level` dots and `rest` name from the package `base` (both below trip_exp)."""
    parts = base.split(".") if base else []
    parts = parts[: len(parts) - (level - 1)] if level > 1 else parts
    return ".".join([*parts, rest] if rest else parts)


def import_module_call(node: ast.Call, mine: str, package_name: str) -> str | None:
    """The module an `importlib.import_module(<literal>)` or `import_module(<literal>)` call
    imports. A name built at run time (`f"{__name__}.{name}"`, as the registry does) names no
    module to check here, so it is left out, as are relative names without a simple package."""
    args = node.args
    if ast.unparse(node.func) not in ("import_module", "importlib.import_module"):
        return None
    if not (args and isinstance(args[0], ast.Constant) and isinstance(args[0].value, str)):
        return None
    name = args[0].value
    if not name.startswith("."):
        return below_trip_exp(name)
    anchor = args[1] if len(args) > 1 else None
    anchor = next((k.value for k in node.keywords if k.arg == "package"), anchor)
    if isinstance(anchor, ast.Constant):  # package="trip_exp.app"
        base = below_trip_exp(str(anchor.value))
    else:  # package=__name__ starts from the module itself, __package__ from its package
        base = {"__name__": mine, "__package__": package_name}.get(getattr(anchor, "id", None))
    if base is None:
        return None
    level = len(name) - len(name.lstrip("."))
    return relative(level, base, name.lstrip(".") or None)


def imports(path: Path, package: Path = PACKAGE) -> set[str]:
    """The trip_exp modules a file imports, relative ones resolved, as `a.b` below trip_exp."""
    mine = module_name(path, package)
    package_name = ".".join(path.relative_to(package).parts[:-1])  # where `.` starts from
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                target = relative(node.level, package_name, node.module)
            elif (target := below_trip_exp(node.module or "")) is None:
                continue
            # `from pkg import mod` imports pkg.mod; `from mod import name`, mod (module_graph
            # walks up to the module); the layer is the top-level name either way.
            found |= {f"{target}.{a.name}".lstrip(".") for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {below_trip_exp(a.name) for a in node.names}
        elif isinstance(node, ast.Call):
            found.add(import_module_call(node, mine, package_name))
    return {f for f in found if f}


def allowed(mine: str, target: str) -> bool:
    return layer_of(target) <= layer_of(mine) or (top(mine), top(target)) in ALLOWED


def violations(files, package: Path = PACKAGE) -> list[str]:
    bad = []
    for path in files:
        mine = module_name(path, package)
        bad += [
            f"trip_exp.{mine} imports trip_exp.{t}"
            for t in imports(path, package)
            if not allowed(mine, t)
        ]
    return sorted(bad)


def test_every_module_imports_only_its_layer_or_lower():
    assert violations(sorted(PACKAGE.rglob("*.py"))) == []


def probe(tmp_path, module: str, source: str) -> list[str]:
    """The violations of one module written into a copy of the layout, not the source tree."""
    path = tmp_path / "trip_exp" / f"{module.replace('.', '/')}.py"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(source)
    return violations([path], tmp_path / "trip_exp")


def test_an_upward_import_is_caught(tmp_path):
    found = probe(
        tmp_path,
        "data._layer_probe",
        "from trip_exp.report.build import main\nfrom ..config import CONF_DIR\n",
    )
    assert found == ["trip_exp.data._layer_probe imports trip_exp.report.build.main"]


def test_an_exception_is_read_whole_not_as_a_prefix(tmp_path, monkeypatch):
    """`approaches` starts with `app`: a rule for `app` must not let it import upward."""
    found = probe(tmp_path, "approaches._layer_probe", "from trip_exp.app import plan\n")
    assert found == ["trip_exp.approaches._layer_probe imports trip_exp.app.plan"]
    assert probe(tmp_path, "pretraining._layer_probe", "import trip_exp.app.plan\n") == []
    monkeypatch.setitem(globals(), "ALLOWED", {("app", "tools")})  # a rule for `app` only
    assert probe(tmp_path, "app._layer_probe", "import trip_exp.tools.readme\n") == []
    found = probe(tmp_path, "approaches._layer_probe", "import trip_exp.tools.readme\n")
    assert found == ["trip_exp.approaches._layer_probe imports trip_exp.tools.readme"]


def test_a_literal_import_module_is_an_import(tmp_path):
    source = "import importlib\nimportlib.import_module('trip_exp.report.build')\n"
    found = probe(tmp_path, "data._layer_probe", source)
    assert found == ["trip_exp.data._layer_probe imports trip_exp.report.build"]
    source = (
        "from importlib import import_module\n"
        "import_module('.stopping', package='trip_exp.app')\n"
        "import_module(f'trip_exp.{name}')\n"  # built at run time: names no module
    )
    found = probe(tmp_path, "data._layer_probe", source)
    assert found == ["trip_exp.data._layer_probe imports trip_exp.app.stopping"]
    probe(tmp_path, "app.__init__", "import_module('.plan', package=__name__)\n")
    assert imports(tmp_path / "trip_exp/app/__init__.py", tmp_path / "trip_exp") == {"app.plan"}


def test_importing_a_higher_subpackage_by_from_is_caught(tmp_path):
    found = probe(tmp_path, "models._layer_probe", "from trip_exp.approaches import x\n")
    assert found == ["trip_exp.models._layer_probe imports trip_exp.approaches.x"]


def doc_layers(text: str) -> tuple[tuple[str, ...], ...]:
    """The layers of the doc's first code block: `label: a ─> b, c ─> d` lines, lowest first,
    a line going on from the one before it; parentheses are comments."""
    layers = []
    for line in text.split("```")[1].strip().splitlines():
        order = re.sub(r"\(.*?\)", "", line.partition(":")[2])
        steps = [s for s in order.split("─>") if s.strip()]
        layers += [tuple(n.strip() for n in s.split(",")) for s in steps]
    return tuple(layers)


def test_the_doc_states_these_layers_and_exceptions():
    text = DOC.read_text()
    assert doc_layers(text) == LAYERS
    # Its list of exceptions: "- `importer -> imported`: why" lines.
    listed = re.findall(r"^- `(\w+) -> (\w+)`: \S.*$", text, re.M)
    assert set(listed) == ALLOWED and len(listed) == len(ALLOWED)


@pytest.mark.parametrize(
    "top", sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and not p.name.startswith("__"))
)
def test_every_subpackage_has_a_layer(top):
    layer_of(top)


def module_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (a package import is its __init__)."""
    files = {module_name(p): p for p in PACKAGE.rglob("*.py")}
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
