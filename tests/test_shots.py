"""docs/report.png is made by `python -m trip_exp.tools.shots` from the committed
results/report.html (the page's digest is in the PNG), and the command makes such a picture."""

from __future__ import annotations

import shutil

import pytest

from trip_exp.tools import shots


def test_the_committed_screenshot_is_of_the_committed_report():
    assert shots.recorded_digest(shots.SHOT) == shots.page_digest(shots.PAGE), (
        "docs/report.png is not of results/report.html: run python -m trip_exp.tools.shots"
    )


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("chromium") is None, reason="needs Debian's chromium")
def test_the_command_screenshots_a_page_and_records_its_digest(tmp_path):
    from PIL import Image

    page = tmp_path / "page.html"
    page.write_text("<html><body style='background:#0072b2'><h1>report</h1></body></html>")
    assert shots.main(["--page", str(page), "--out", str(tmp_path / "shot.png")]) == 0
    with Image.open(tmp_path / "shot.png") as image:
        assert image.size == shots.SIZE
        assert image.getpixel((shots.SIZE[0] - 5, shots.SIZE[1] - 5))[:3] == (0, 114, 178)
    assert shots.recorded_digest(tmp_path / "shot.png") == shots.page_digest(page)
    assert shots.main(["--page", str(tmp_path / "none.html")]) == 2  # one line, no picture
