"""The report page in a real headless browser (Debian's Chromium): images load, the console stays clean.

scripts/setup.sh installs chromium-headless-shell where apt-get works (as CI does). Where it is
absent these tests skip and say why; with CI=true they fail instead, so CI never skips them.
"""

from __future__ import annotations

import os

import pytest

from neuroloop_nodes.report.browser_check import check_page, find_browser
from neuroloop_nodes.report.page import write_report

from ..conftest import REPO
from .test_page import _run_dir


@pytest.fixture(scope="module")
def browser() -> str:
    path = find_browser()
    if path is None:
        why = ("no headless Chromium (chromium-headless-shell / chromium) on this machine: scripts/setup.sh installs "
               "it with apt-get where it runs as root; this browser check was skipped")
        if os.environ.get("CI"):
            pytest.fail(why.replace("was skipped", "must run in CI"))
        pytest.skip(why)
    return path


def test_the_checker_sees_a_broken_image_and_a_console_error(browser, tmp_path):
    page = tmp_path / "bad.html"
    page.write_text('<!doctype html><title>bad</title><img alt="broken" src="data:image/png;base64,AAAA">'
                    '<script>console.error("boom")</script>')
    res = check_page(page, browser=browser)
    assert res["title"] == "bad"
    assert res["images"] == [{"alt": "broken", "complete": True, "width": 0, "height": 0, "type": "image/png"}]
    assert any("boom" in e for e in res["errors"]), res["errors"]


def test_the_report_page_renders_every_image_without_console_errors(browser, tmp_path):
    page = write_report(_run_dir(tmp_path), bag=REPO / "bags" / "sample_loop", video=False)
    shot = tmp_path / "shot.png"
    res = check_page(page, screenshot=shot, browser=browser)
    assert res["errors"] == []
    assert [i["alt"] for i in res["images"]] == ["learning curve", "feedback timeline", "confusion matrix",
                                                 "augmentation distribution", "throughput and latency"]
    assert all(i["complete"] and i["width"] > 300 and i["height"] > 200 for i in res["images"]), res["images"]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 50_000
