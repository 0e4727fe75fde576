"""The pinned environment: the README's install gives exactly the locked versions, the report
records the environment, and check_results names what differs from that record."""

from __future__ import annotations

import json

from packaging.requirements import Requirement

from trip_exp.config import PROJECT_ROOT
from trip_exp.tools.check_results import environment_note
from trip_exp.tracking import environment

LOCK = PROJECT_ROOT / environment.LOCK_FILE
TOOLS_LOCK = PROJECT_ROOT / "requirements-tools.lock"  # tools that compute no number


def test_every_locked_package_is_installed_at_its_locked_version():
    """What `pip install --no-deps -r requirements.lock -r requirements-tools.lock -e .` (README,
    .ci/run) gives."""
    pins = environment.locked_versions(LOCK)
    assert len(pins) > 100 and "torch" in pins and "numpy" in pins
    pins |= environment.locked_versions(TOOLS_LOCK)
    assert "pytest-xdist" in pins
    installed = environment.installed_versions(pins)
    wrong = {
        n: (installed[n], v)
        for n, v in pins.items()
        if not environment._same_version(installed[n], v)
    }
    assert not wrong, f"installed (have, locked): {wrong}"


def test_the_lock_satisfies_the_projects_requirements():
    import tomllib  # Python 3.11, the locked one

    project = tomllib.loads((PROJECT_ROOT / "pyproject.toml").read_text())["project"]
    pins = environment.locked_versions(LOCK) | environment.locked_versions(TOOLS_LOCK)
    for line in project["dependencies"] + project["optional-dependencies"]["dev"]:
        req = Requirement(line)
        name = req.name.lower().replace("_", "-")
        assert name in pins, f"{req.name} is not in {LOCK.name}"
        assert req.specifier.contains(pins[name].split("+")[0]), (req, pins[name])


def test_a_record_of_another_environment_is_named_in_one_line(tmp_path):
    record = environment.describe(LOCK)
    (tmp_path / "results").mkdir()
    (tmp_path / environment.LOCK_FILE).write_text(LOCK.read_text())
    (tmp_path / "results" / "environment.json").write_text(json.dumps(record))
    assert environment_note(tmp_path) is None  # the same environment, CPU and all
    record["cpu"] = {"model": "AMD EPYC", "isa": "avx2"}  # another CPU is not a mismatch
    record["packages"]["numpy"] = "1.26.0"
    record["python"] = "3.12.1"
    (tmp_path / "results" / "environment.json").write_text(json.dumps(record))
    note = environment_note(tmp_path)
    assert note.count("\n") == 0 and note.startswith("note: this environment differs")
    assert "numpy " in note and "(recorded 1.26.0)" in note and "(recorded 3.12.1)" in note
    assert "EPYC" not in note
    (tmp_path / "results" / "environment.json").unlink()
    assert "not recorded" in environment_note(tmp_path)


def test_the_committed_results_record_the_locked_environment():
    record = json.loads((PROJECT_ROOT / "results" / "environment.json").read_text())
    pins = environment.locked_versions(LOCK)
    assert {n: v.split("+")[0] for n, v in record["packages"].items()} == {
        n: v.split("+")[0] for n, v in pins.items()
    }
    assert record["cpu"]["model"] and record["python"]


def test_check_results_names_another_cpu_and_what_follows(monkeypatch):
    """Same CPU and level: silent. Another CPU at the recorded level: the same bits expected.
    A wider CPU at its own level: pin it. A CPU that cannot run the level: other nets."""
    from trip_exp.tracking import environment

    avx2 = {"cpu": {"model": "AMD EPYC", "isa": "avx2"}, "kernels": "avx2"}
    monkeypatch.setattr(environment, "cpu", lambda: {"model": "AMD EPYC", "isa": "avx2"})
    monkeypatch.delenv("ATEN_CPU_CAPABILITY", raising=False)
    assert environment.cpu_note(avx2) is None
    monkeypatch.setattr(environment, "cpu", lambda: {"model": "Xeon", "isa": "avx512+amx"})
    assert "TRIP_EXP_KERNELS=avx2" in environment.cpu_note(avx2)
    monkeypatch.setenv("ATEN_CPU_CAPABILITY", "avx2")
    assert "the same bits" in environment.cpu_note(avx2)
    monkeypatch.delenv("ATEN_CPU_CAPABILITY")
    monkeypatch.setattr(environment, "cpu", lambda: {"model": "Neoverse", "isa": "aarch64"})
    assert "cannot run" in environment.cpu_note(avx2)


def test_the_runtime_lock_is_the_result_codes_closure_and_no_more():
    """Every result stage depends on requirements.lock, so a tool's pin there (dvc, pytest,
    ruff) would make the results stale: it holds exactly what pyproject's dependencies, less
    dvc, need transitively; the tools' lock holds the rest."""
    from importlib import metadata

    import tomllib

    project = tomllib.loads((PROJECT_ROOT / "pyproject.toml").read_text())["project"]
    roots = [Requirement(d) for d in project["dependencies"] if Requirement(d).name != "dvc"]
    need, stack = set(), list(roots)
    while stack:
        req = stack.pop()
        name = req.name.lower().replace("_", "-").replace(".", "-")
        if name in need:
            continue
        need.add(name)
        for line in metadata.distribution(req.name).requires or []:
            sub = Requirement(line)
            extras = [""] + sorted(req.extras)
            if sub.marker is None or any(sub.marker.evaluate({"extra": e}) for e in extras):
                stack.append(sub)
    runtime = set(environment.locked_versions(LOCK))
    tools = set(environment.locked_versions(TOOLS_LOCK))
    assert runtime == need, (sorted(runtime - need), sorted(need - runtime))
    assert not runtime & tools and {"dvc", "pytest", "ruff"} <= tools
