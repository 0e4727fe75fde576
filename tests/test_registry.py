"""The approach registry is the one place an approach is named: no registered name appears as
a string constant in a comparison or as a dict key in the package outside `approaches/`, so
the dry run, the figures, the report's rows, the pretraining and the schema take what they
know of an approach from its entry. Data files (claims.yaml, the paper's tables) are exempt."""

from __future__ import annotations

import ast

from trip_exp.approaches import names
from trip_exp.config import PROJECT_ROOT

PACKAGE = PROJECT_ROOT / "trip_exp"


def named_constants(tree: ast.AST, registered: set[str]) -> list[tuple[int, str]]:
    """(line, name) of each registered name compared against or used as a dict key."""
    found = []

    def strings(node):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            yield node
        elif isinstance(node, ast.Tuple | ast.List | ast.Set):
            for elt in node.elts:
                yield from strings(elt)

    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            candidates = [c for side in (node.left, *node.comparators) for c in strings(side)]
        elif isinstance(node, ast.Dict):
            candidates = [c for k in node.keys if k is not None for c in strings(k)]
        else:
            continue
        found += [(c.lineno, c.value) for c in candidates if c.value in registered]
    return found


def offenders(root=PACKAGE) -> list[str]:
    registered = set(names())
    out = []
    for path in sorted(root.rglob("*.py")):
        if "approaches" in path.relative_to(root).parts[:1]:
            continue
        for line, name in named_constants(ast.parse(path.read_text()), registered):
            out.append(f"{path.relative_to(root)}:{line}: {name!r}")
    return out


def test_no_registered_name_outside_the_registry():
    assert offenders() == []


def test_the_check_finds_a_name_in_a_comparison_and_a_dict_key(tmp_path):
    probe = tmp_path / "trip_exp" / "report" / "probe.py"
    probe.parent.mkdir(parents=True)
    probe.write_text(
        "def f(r):\n"
        "    if r.fusion == 'none' or r.key in ('tripnet', 'x'):\n"
        "        return {'late_prop': 1}\n"
        "    return r.fusion != 'unregistered'\n"
    )
    assert offenders(tmp_path / "trip_exp") == [
        "report/probe.py:2: 'none'",
        "report/probe.py:2: 'tripnet'",
        "report/probe.py:3: 'late_prop'",
    ]
