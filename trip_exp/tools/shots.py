"""``python -m trip_exp.tools.shots``: `docs/report.png`, the first screen of
`results/report.html` as headless Chromium (Debian's `chromium`) shows it, with the page's
sha256 written into the PNG (a `report-sha256` text chunk), so a test can tell that the picture
is of the committed page. Run it after the report stage."""

from __future__ import annotations

import argparse
import hashlib
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from trip_exp.config import PROJECT_ROOT

PAGE = PROJECT_ROOT / "results" / "report.html"
SHOT = PROJECT_ROOT / "docs" / "report.png"
KEY = "report-sha256"
SIZE = (1280, 1000)


def page_digest(page: Path) -> str:
    return hashlib.sha256(Path(page).read_bytes()).hexdigest()


def recorded_digest(shot: Path) -> str | None:
    """The page digest a screenshot was made of (None: not made by this command)."""
    from PIL import Image

    with Image.open(shot) as image:
        return image.text.get(KEY) if hasattr(image, "text") else None


def screenshot(page: Path, shot: Path, chromium: str) -> None:
    from PIL import Image
    from PIL.PngImagePlugin import PngInfo

    with tempfile.TemporaryDirectory(prefix="shot-") as tmp:
        raw = Path(tmp) / "raw.png"
        cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"]
        cmd += ["--disable-dev-shm-usage", f"--window-size={SIZE[0]},{SIZE[1]}"]
        cmd += [f"--user-data-dir={tmp}/profile", f"--screenshot={raw}", page.resolve().as_uri()]
        subprocess.run(cmd, capture_output=True, timeout=120, check=False)
        if not raw.is_file():
            raise SystemExit(f"error: chromium wrote no screenshot of {page}")
        info = PngInfo()
        info.add_text(KEY, page_digest(page))
        with Image.open(raw) as image:
            image.save(shot, pnginfo=info, optimize=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trip_exp.tools.shots", description=__doc__)
    parser.add_argument("--page", type=Path, default=PAGE, help="default: results/report.html")
    parser.add_argument("--out", type=Path, default=SHOT, help="default: docs/report.png")
    args = parser.parse_args(argv)
    chromium = shutil.which("chromium")
    if chromium is None:
        print("error: needs Debian's chromium (apt-get install chromium)", file=sys.stderr)
        return 2
    if not args.page.is_file():
        print(f"error: {args.page} does not exist: run the report stage first", file=sys.stderr)
        return 2
    screenshot(args.page, args.out, chromium)
    print(f"wrote {args.out} ({SIZE[0]} x {SIZE[1]}) of {args.page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
