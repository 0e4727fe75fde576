"""The software and machine a result was made with: what `results/environment.json` records
and what `check_results` compares the running environment with.

Packages are compared by name and version against `requirements.lock` (the pinned set the
README installs). The CPU is recorded but is not a mismatch: the data bytes do not depend on
it, the trained nets do (other kernels round differently; docs/reproducibility.md gives how far
the numbers move).
"""

from __future__ import annotations

import json
import os
import platform
import re
import zlib
from importlib import metadata
from pathlib import Path

LOCK_FILE = "requirements.lock"
_PIN = re.compile(r"^([A-Za-z0-9_.\-]+)==([^\s;#]+)")


def locked_versions(lock: Path) -> dict[str, str]:
    """Package name (normalised) -> pinned version, from a `name==version` lock file."""
    pins = {}
    for line in Path(lock).read_text().splitlines():
        if m := _PIN.match(line.strip()):
            pins[_normal(m[1])] = m[2]
    return pins


def installed_versions(names) -> dict[str, str | None]:
    """The installed version of each package, None where it is not installed."""
    found = {}
    for name in names:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _same_version(installed: str | None, pinned: str) -> bool:
    # A local build label (torch's "+cpu") is the same release as the pin without it.
    return installed is not None and installed.split("+")[0] == pinned.split("+")[0]


def cpu() -> dict[str, str]:
    """The CPU's model and the widest SIMD it offers (what picks numpy's, oneDNN's kernels)."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
                break
    except OSError:
        pass
    isa = "avx512" if "avx512f" in flags else "avx2" if "avx2" in flags else platform.machine()
    if "amx_bf16" in flags:
        isa += "+amx"
    return {"model": model, "isa": isa}


def kernel_level() -> str:
    """The instruction-set level this process's kernels run at: ATen's, which
    `ATEN_CPU_CAPABILITY` caps (`trip_exp.kernels` pins it with numpy's, OpenCV's, oneDNN's,
    MKL's and OpenBLAS's), else the widest the CPU offers. A net trained at another level has
    other bits."""
    pinned = os.environ.get("ATEN_CPU_CAPABILITY", "").strip().lower()
    return pinned or cpu()["isa"].split("+")[0]


def mkl_path() -> str:
    """MKL's code path (`MKL_CBWR`; `auto`: MKL's own pick for this CPU and vendor)."""
    return os.environ.get("MKL_CBWR", "").strip() or "auto"


def system() -> dict[str, str]:
    """Python, the platform and the C libraries below it."""
    return {
        "python": platform.python_version(),
        "platform": f"{platform.system()} {platform.machine()}",
        "libc": " ".join(platform.libc_ver()).strip(),
        "zlib": zlib.ZLIB_RUNTIME_VERSION,  # the label files' compression (scipy's savemat)
    }


def describe(lock: Path) -> dict:
    """This process's environment: `system`, the CPU, and the installed version of every
    locked package."""
    pins = locked_versions(lock) if Path(lock).exists() else {}
    return system() | {
        "cpu": cpu(),
        "kernels": kernel_level(),
        "mkl_cbwr": mkl_path(),
        "packages": installed_versions(sorted(pins)),
    }


def differences(recorded: dict) -> list[str]:
    """What differs between a recorded environment and this one, as short phrases; the CPU
    is left out (see the module's doc)."""
    now = system()
    out = [
        f"{key} {now[key]} (recorded {recorded.get(key)})"
        for key in ("python", "platform", "zlib")
        if recorded.get(key) != now[key]
    ]
    packages = recorded.get("packages", {})
    installed = installed_versions(sorted(packages))
    for name, version in sorted(packages.items()):
        if version is not None and not _same_version(installed[name], version):
            out.append(f"{name} {installed[name] or 'not installed'} (recorded {version})")
    return out


def write(path: Path, lock: Path) -> None:
    Path(path).write_text(json.dumps(describe(lock), indent=1, sort_keys=True) + "\n")


# The kernel levels this machine can run at, from the CPU's widest: a wider CPU can be pinned
# to a narrower level (`TRIP_EXP_KERNELS`, trip_exp/kernels.py), never the other way.
LEVELS = ("default", "avx2", "avx512")


def cpu_note(recorded: dict) -> str | None:
    """One line when this CPU or kernel level is not the recorded one, saying what follows."""
    mine, level = cpu(), kernel_level()
    was = recorded.get("cpu", {})
    wanted = recorded.get("kernels") or str(was.get("isa", "")).split("+")[0]
    if mine == was and level == wanted:
        return None
    here = f"this CPU is {mine['model']} ({mine['isa']}), kernels at {level}"
    then = f"the results were made on {was.get('model', '?')} ({was.get('isa', '?')})"
    widest = mine["isa"].split("+")[0]
    if wanted in LEVELS and widest in LEVELS and LEVELS.index(widest) >= LEVELS.index(wanted):
        if level == wanted:
            return f"note: {here}; {then}: at the same kernel level ({wanted}), the same bits"
        return (
            f"note: {here}; {then}, kernels at {wanted}: run at that level "
            f"(TRIP_EXP_KERNELS={wanted}, the default) for the same bits; at {level} other nets "
            "are trained, with verdicts expected to hold (docs/reproducibility.md)"
        )
    return (
        f"note: {here}; {then}, kernels at {wanted}, which this machine cannot run: other nets "
        "are trained, with verdicts expected to hold (docs/reproducibility.md)"
    )
