"""dvc.yaml's dependency lists: every module a stage's command runs is among the stage's deps
(so a code change that can move a number reruns the stage), and the lists name files and
folders that exist."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from trip_exp.config import PROJECT_ROOT

DVC = yaml.safe_load((PROJECT_ROOT / "dvc.yaml").read_text())
PARAMS = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())
# Imported, but cannot change what the stage writes: the plumbing (`result_code`'s docstring).
PLUMBING = (
    "trip_exp/__init__.py",
    "trip_exp/__main__.py",
    "trip_exp/errors.py",
    "trip_exp/progress.py",
    "trip_exp/locking.py",
    "trip_exp/result_code.py",
    "trip_exp/tracking/",
    "trip_exp/app/",
    "trip_exp/tools/",
)


def plumbing(module: str) -> bool:
    return module.startswith(PLUMBING)


def stage_deps(name: str) -> list[str]:
    stage = DVC["stages"][name]
    return stage.get("do", stage)["deps"]


def covered(module: str, deps: list[str]) -> bool:
    return any(module == d or module.startswith(d.rstrip("/") + "/") for d in deps)


def modules_used(code: str) -> set[str]:
    """The trip_exp source files a snippet imports when run in a fresh interpreter."""
    probe = (
        code
        + "\nimport sys, json\nfrom pathlib import Path\n"
        + "root = Path(sys.modules['trip_exp'].__file__).parents[1]\n"
        + "mods = [m for n, m in list(sys.modules.items()) if n.startswith('trip_exp')]\n"
        + "print(json.dumps(sorted(str(Path(m.__file__).relative_to(root)) for m in mods "
        + "if getattr(m, '__file__', None))))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, cwd=PROJECT_ROOT
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


EXPERIMENT = """
from hydra import compose, initialize_config_dir
import trip_exp.__main__, trip_exp.app.callbacks
from trip_exp.config import CONF_DIR
from trip_exp.app.experiment import run
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    for over in {runs}:
        # one fold each (ground_floor): the same code runs as for four
        cfg = compose("config", ["profile=smoke", "folds=ground_floor", *over, "model.init=weights",
                                 "data.root={root}", "data.hha_root={hha}"])
        run(cfg, progress=False)
"""


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    """Data made as the data and hha stages make it."""
    tmp = tmp_path_factory.mktemp("stage")
    root, hha = tmp / "twin", tmp / "hha"
    for args in (
        ["synth", "--profile", "smoke", "--out", str(root), "--no-hha"],
        ["hha", str(root), "--out", str(hha), "--floor-limit", "1.9"],
    ):
        proc = subprocess.run(
            [sys.executable, "-m", "trip_exp.data", *args],
            cwd=PROJECT_ROOT,
            capture_output=True,
            text=True,
        )
        assert proc.returncode == 0, proc.stderr
    return root, hha


@pytest.mark.parametrize(("net", "modality"), [("hha", "hha"), ("tripnet", "rgb")])
def test_the_pretrain_stage_depends_on_every_module_it_runs(net, modality, tmp_path):
    overrides, stage = [f"net={net}"], "pretrain"
    used = modules_used(
        f"""
from hydra import compose, initialize_config_dir
from trip_exp.config import CONF_DIR
import trip_exp.app.callbacks
from trip_exp.pretraining.pretrain import pretrain
with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
    cfg = compose("pretrain", ["profile=smoke", *{overrides!r}])
pretrain(cfg, "{modality}", "{tmp_path}/net.pt", progress=False)
"""
    )
    deps = stage_deps(stage)
    missing = sorted(m for m in used if not plumbing(m) and not covered(m, deps))
    assert not missing, f"dvc.yaml stage {stage} runs {missing} but does not depend on them"


def test_report_stage_depends_on_the_report_code():
    used = modules_used(
        "import trip_exp.report.build, trip_exp.report.figures, trip_exp.tracking.runs, "
        "trip_exp.report.evidence"
    )
    deps = stage_deps("report")
    # The report reads runs, not composed configs: the config schema cannot change it.
    missing = sorted(
        m
        for m in used
        if not plumbing(m) and not m.startswith("trip_exp/config/") and not covered(m, deps)
    )
    assert not missing, f"dvc.yaml stage report runs {missing} but does not depend on them"
    # it composes runs' configs (the protocol section), but a reworded --help reruns nothing
    assert not {"conf", "conf/hydra", "conf/tracking"} & set(deps)
    groups = {p.name for p in (PROJECT_ROOT / "conf").iterdir() if p.is_dir()}
    composed = groups - {"hydra", "tracking", "net", "sweep"}  # net, sweep: not in config.yaml
    assert {f"conf/{g}" for g in composed} | {"conf/config.yaml"} <= set(deps)


def test_every_dependency_exists():
    for name, stage in DVC["stages"].items():
        for dep in stage.get("do", stage)["deps"]:
            if "${" in dep or dep.startswith(("data/", "results/")):
                continue  # made by an earlier stage
            assert Path(PROJECT_ROOT, dep).exists(), f"stage {name}: no {dep}"


def test_what_dvc_repro_writes_does_not_make_the_code_dirty(tmp_path):
    from trip_exp.tracking.provenance import git_state

    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run(["git", "init", "-q"], cwd=tmp_path, check=True)
    for name in ("dvc.lock", "results/table1.md", "code.py"):
        Path(tmp_path, name).parent.mkdir(parents=True, exist_ok=True)
        Path(tmp_path, name).write_text("a\n")
    subprocess.run([*git, "add", "-A"], cwd=tmp_path, check=True)
    subprocess.run([*git, "commit", "-qm", "c"], cwd=tmp_path, check=True)
    Path(tmp_path, "dvc.lock").write_text("b\n")
    Path(tmp_path, "results/table1.md").write_text("b\n")
    Path(tmp_path, "data").mkdir()
    Path(tmp_path, "data/pretrained.pt").write_text("w")
    assert git_state(tmp_path)["dirty"] == "false"
    Path(tmp_path, "code.py").write_text("b\n")
    state = git_state(tmp_path)
    assert (
        state["dirty"] == "true" and "code.py" in state["diff"] and "dvc.lock" not in state["diff"]
    )


def test_the_reports_staging_folder_does_not_make_the_code_dirty():
    """The report writes into `.report-*/` beside its output folder (the project root for
    `--out results`) while it records the git state: git must not see that folder, or every
    committed report says "dirty"."""
    import tempfile

    with tempfile.TemporaryDirectory(dir=PROJECT_ROOT, prefix=".report-") as tmp:
        Path(tmp, "table1.md").write_text("staged\n")
        seen = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=normal", "--", tmp],
            cwd=PROJECT_ROOT, capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
    assert seen == ""


def test_check_results_names_stages_whose_code_changed_since_the_lock(tmp_path):
    """A two-stage pipeline like ours: committed data (cache: false) and a committed result.
    Up to date in a fresh clone; stale once the training code changes or the data is gone."""
    from trip_exp.tools.check_results import stale_stages

    repo = tmp_path / "repo"
    repo.mkdir()
    (repo / "make_data.py").write_text("print('data')\n")
    (repo / "train.py").write_text("print('train')\n")
    (repo / "dvc.yaml").write_text(
        yaml.safe_dump(
            {
                "stages": {
                    "data": {
                        "cmd": "mkdir -p data/twin && echo 1 > data/twin/f",
                        "deps": ["make_data.py"],
                        "outs": [{"data/twin": {"cache": False}}],
                    },
                    "train": {
                        "cmd": "mkdir -p results && cat data/twin/f > results/t.txt",
                        "deps": ["data/twin", "train.py"],
                        "outs": [{"results/t.txt": {"cache": False}}],
                    },
                }
            }
        )
    )
    env = {**__import__("os").environ, "DVC_NO_ANALYTICS": "1"}
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t"]

    def sh(*args, cwd=repo):
        proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True, env=env)
        assert proc.returncode == 0, proc.stderr
        return proc

    sh("git", "init", "-q")
    sh(sys.executable, "-m", "dvc", "init", "-q")
    sh(sys.executable, "-m", "dvc", "repro")
    sh(*git, "add", "-A")
    sh(*git, "commit", "-qm", "results")
    clone = tmp_path / "clone"
    sh("git", "clone", "-q", str(repo), str(clone), cwd=tmp_path)
    assert stale_stages(clone) == {}
    (clone / "train.py").write_text("print('train, changed')\n")
    stale = stale_stages(clone)
    assert list(stale) == ["train"] and "train.py modified" in stale["train"]
    proc = subprocess.run(
        [sys.executable, "-m", "trip_exp.tools.check_results"],
        cwd=clone,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 1 and "stale results: stages train" in proc.stderr
    sh("git", "checkout", "train.py", cwd=clone)
    (clone / "data" / "twin" / "f").unlink()
    assert "data" in stale_stages(clone)


def test_committed_results_match_the_committed_code():
    """The invariant CI enforces: every stage is up to date at HEAD."""
    from trip_exp.tools.check_results import stale_stages

    stale = stale_stages(PROJECT_ROOT)
    assert not stale, (
        f"stale results: stages {', '.join(stale)} differ from dvc.lock "
        f"({'; '.join(next(iter(stale.values()))[:3])}); run `dvc repro` and commit dvc.lock, "
        "results/ and data/pretrained/"
    )


def test_the_readme_shows_the_committed_results():
    """The README's results section is `python -m trip_exp.tools.readme`'s rendering of results/."""
    from trip_exp.tools.readme import END, START, section

    readme = (PROJECT_ROOT / "README.md").read_text()
    quoted = START + readme.split(START)[1].split(END)[0] + END
    assert quoted == section(PROJECT_ROOT / "results"), "run `python -m trip_exp.tools.readme`"


def approaches_of(stage: str) -> list[str]:
    """The approaches an experiment stage runs, read from dvc.yaml and params.yaml: a foreach
    stage's key, a `+sweep=grid_<approach>` command's approach, or the approaches of the
    `+approach=` files its command (or else its sweep) lists (Table II)."""
    import re

    from trip_exp.approaches import key as approach_key

    name, _, key = stage.partition("@")
    cmd = DVC["stages"][name].get("do", DVC["stages"][name])["cmd"]
    if key:
        return [key]
    if grid := re.search(r"\+sweep=grid_(\w+)", cmd):
        return [grid[1]]
    params = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())

    def resolved(value: str) -> str:  # ${a.b} from params.yaml
        if m := re.fullmatch(r"\$\{([\w.]+)\}", value):
            a, b = m[1].split(".")
            return params[a][b]
        return value

    if on_command_line := re.search(r"\+approach=(\S+)", cmd):
        listed = resolved(on_command_line[1])
    else:
        sweep = resolved(re.search(r"\+sweep=(\S+)", cmd)[1])
        sweep_file = PROJECT_ROOT / "sweeps" / f"{sweep}.yaml"
        listed = yaml.safe_load(sweep_file.read_text())["hydra"]["sweeper"]["params"]["+approach"]
    found = set()
    for option in listed.split(","):
        chosen = {"model": "fcn32s_vgg16"}
        for entry in yaml.safe_load(
            (PROJECT_ROOT / "conf/approach" / f"{option}.yaml").read_text()
        )["defaults"]:
            if isinstance(entry, dict):
                for k, v in entry.items():
                    chosen[k.removeprefix("override ").strip("/")] = v
        found.add(
            approach_key(
                option if option == "tripnet" else chosen["model"], chosen.get("fusion", "none")
            )
        )
    return sorted(found)


def experiment_stages() -> list[str]:
    params = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())
    stages = []
    for name, stage in DVC["stages"].items():
        if "python -m trip_exp " not in stage.get("do", stage)["cmd"] + " ":
            continue
        stages += [f"{name}@{k}" for k in params[name]] if "foreach" in stage else [name]
    return stages


STAGE_APPROACHES = {s: approaches_of(s) for s in experiment_stages()}


def code_deps(stage: str) -> set[str]:
    name, _, key = stage.partition("@")
    item = PARAMS[name][key] if key else {}
    deps = set()
    for d in stage_deps(name):
        d = d.replace("${key}", key)
        for k, v in item.items():
            d = d.replace(f"${{item.{k}}}", str(v))
        if d.startswith("trip_exp/"):
            deps.add(d)
    return deps


@pytest.mark.parametrize("stage", sorted(STAGE_APPROACHES))
def test_experiment_stage_code_deps_are_the_result_code_definition(stage):
    """dvc.yaml's code deps, the resume key's fingerprint and the pretrained-net key follow
    one definition (`trip_exp/result_code.py`)."""
    from trip_exp.approaches import get
    from trip_exp.result_code import stage_code
    from trip_exp.tracking.provenance import sources_of

    names = STAGE_APPROACHES[stage]
    assert code_deps(stage) == set(stage_code({n: sources_of(get(n)) for n in names}))


def test_every_table_one_approach_of_the_paper_has_its_stage():
    from trip_exp.approaches import every

    table1 = {a.name for a in every() if a.table == "I" and a.in_paper}
    staged = {a for s, names in STAGE_APPROACHES.items() if s != "table2" for a in names}
    assert table1 <= staged <= {a.name for a in every()}
    assert set(STAGE_APPROACHES["table2"]) == {"none", "tripnet"}
    # TripNet's jobs, the long ones, are dispatched first (the sweep's order)
    params = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())
    assert params["table2"]["approaches"].split(",")[0] == "tripnet"


def test_the_pretrained_cache_key_covers_the_code_the_pretrain_stage_depends_on():
    """A change that makes `dvc repro` pretrain again also makes an on-demand net
    (`model.init=twin`) be made again instead of read from the cache."""
    from trip_exp.result_code import PRETRAIN, PRETRAIN_TRIPNET

    # one stage makes every net; each net's key is its own code
    code = {d for d in stage_deps("pretrain") if d.startswith("trip_exp/")}
    assert code == set(PRETRAIN) | set(PRETRAIN_TRIPNET)


def test_the_pretrain_stage_makes_every_net_the_experiments_read():
    """Its multirun's nets are the files its outs name and the weights params.yaml points at."""
    cmd = DVC["stages"]["pretrain"]["cmd"]
    nets = re.search(r"net=(\S+)", cmd).group(1).split(",")
    assert nets[0] == "tripnet"  # the longest job first
    outs = {next(iter(o)) for o in DVC["stages"]["pretrain"]["outs"]}
    stems = ["tripnet-rgb" if n == "tripnet" else n for n in nets]
    files = {f"data/pretrained/{stem}.{ext}" for stem in stems for ext in ("pt", "json")}
    assert outs == files
    params = yaml.safe_load((PROJECT_ROOT / "params.yaml").read_text())
    assert set(params["weights"].values()) <= outs
    for net in nets:
        assert (PROJECT_ROOT / "conf" / "net" / f"{net}.yaml").is_file()


def test_an_approach_depends_on_no_other_approach_module_but_its_sources():
    """So adding an approach (a module in trip_exp/approaches/) changes no other approach's
    stage deps or resume key: each names the registry, its own module and the modules of the
    approaches whose nets it combines, never the folder."""
    from trip_exp.approaches import get, names
    from trip_exp.result_code import approach_code
    from trip_exp.tracking.provenance import sources_of

    for name in names():
        approach = get(name)
        sources = approach.sources(approach.modalities[0]).values() if approach.sources else []
        expected = {"__init__.py", f"{name}.py"} | {f"{fusion}.py" for fusion, _ in sources}
        mine = {p for p in approach_code(name, sources_of(approach)) if "approaches" in p}
        assert mine == {f"trip_exp/approaches/{f}" for f in expected}, name


def probes() -> list:
    """(stage, approach) for every approach every experiment stage runs, from dvc.yaml and the
    registry. The fast suite probes each combining approach and one training approach of two
    streams (they run the shared code); the slow suite every other one."""
    from trip_exp.approaches import get

    fast_training = next(
        a.name for s in sorted(STAGE_APPROACHES) for a in map(get, STAGE_APPROACHES[s])
        if a.trains and a.streams == 2
    )  # fmt: skip
    out = []
    for stage, names in sorted(STAGE_APPROACHES.items()):
        for name in names:
            entry = get(name)
            slow = entry.trains and name != fast_training or stage.startswith("table2")
            out.append(pytest.param(stage, name, marks=[pytest.mark.slow] if slow else []))
    return out


def probe_overrides(name: str) -> list[str]:
    """A job of the approach: a net of its own is a `model` option, a fusion a `fusion` one."""
    from trip_exp.approaches import get

    entry = get(name)
    group = "model" if entry.fixed else "fusion"
    return [f"{group}={name}", f"modality={entry.modalities[-1]}"]


@pytest.mark.parametrize(("stage", "approach"), probes())
def test_experiment_stages_depend_on_every_module_they_run(stage, approach, twin):
    """What an experiment stage's job imports is its deps or plumbing: an approach's job
    imports no other approach's module but its sources'."""
    root, hha = twin
    used = modules_used(EXPERIMENT.format(runs=[probe_overrides(approach)], root=root, hha=hha))
    deps = code_deps(stage)
    missing = sorted(m for m in used if not plumbing(m) and not covered(m, deps))
    assert not missing, f"dvc.yaml stage {stage} runs {missing} but does not depend on them"
    assert not any(m.startswith(("trip_exp/report/", "trip_exp/pretraining/")) for m in deps)


def test_the_pretrained_nets_do_not_follow_the_experiments_kernels():
    """The nets are every experiment's inputs: made on the CPU at `pretrain_kernels`, so that
    `kernels: native` (or a GPU) changes the fine-tuning only, never the nets it starts from."""
    stage = DVC["stages"]["pretrain"]
    assert "TRIP_EXP_KERNELS=${pretrain_kernels} " in stage["cmd"]
    assert "${kernels}" not in stage["cmd"] and " train.device=cpu" in stage["cmd"]
    names = {p if isinstance(p, str) else next(iter(p)) for p in stage["params"]}
    assert "pretrain_kernels" in names and "kernels" not in names
    assert PARAMS["pretrain_kernels"] == "avx2"
    for name in ("table1", "combine", "table2"):
        stage = DVC["stages"][name]
        cmd = stage["do"]["cmd"] if "do" in stage else stage["cmd"]
        assert "TRIP_EXP_KERNELS=${kernels} " in cmd, name
