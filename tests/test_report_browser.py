"""report.html opened in a real headless Chromium: every image loads, the page is not blank."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]


@pytest.fixture(scope="module")
def chromium():
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium for the browser test")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return CHROMIUM


def _run(chromium, tmp_path, *args):
    prof = tmp_path / "profile"
    return subprocess.run([chromium, *FLAGS, f"--user-data-dir={prof}", *args],
                          capture_output=True, text=True, timeout=180)


def test_report_images_load_in_chromium(chromium, demo_dir, tmp_path):
    url = (demo_dir / "report.html").resolve().as_uri()
    p = _run(chromium, tmp_path, "--virtual-time-budget=5000", "--dump-dom", url)
    assert p.returncode == 0, p.stderr[-2000:]
    m = re.search(r'data-images="(\d+)" data-broken-images="(\d+)"', p.stdout)
    assert m, p.stdout[-500:]
    assert int(m.group(1)) >= 6 and int(m.group(2)) == 0


@pytest.mark.slow
def test_report_screenshot_is_not_blank(chromium, demo_dir, tmp_path):
    shot = tmp_path / "shot.png"
    url = (demo_dir / "report.html").resolve().as_uri()
    p = _run(chromium, tmp_path, f"--screenshot={shot}", "--window-size=1280,2400",
             "--virtual-time-budget=5000", url)
    assert shot.exists(), p.stderr[-2000:]
    from matplotlib.image import imread

    img = imread(shot)[..., :3]
    assert img.shape[0] >= 2000
    assert img.std() > 0.05  # blank pages are uniform
    assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 500
