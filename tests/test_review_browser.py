"""review.html in a real headless Chromium driven by Selenium: drag, download, re-analyse.

The page is driven as a user would: handles are dragged with the mouse, the exclusion box is
ticked, "Download overrides" is clicked and the file the browser saves is read back. Its values
must equal what the page shows after the drag (and the drag distance in pixels divided by the
panel's scale); then ``ligfit analyze --overrides`` must use them.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import pandas as pd
import pytest

from .conftest import run_cli

DEMO = Path(__file__).resolve().parent.parent / "src" / "ligfit" / "data" / "demo" / "study.toml"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if CHROMIUM is None or CHROMEDRIVER is None:
        if os.environ.get("CI"):
            pytest.fail("CI must install Debian's chromium and chromium-driver")
        pytest.skip("chromium / chromedriver are not installed (apt-get install chromium "
                    "chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    downloads = tmp_path_factory.mktemp("downloads")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,1000",
                 "--force-device-scale-factor=1", "--disable-background-networking",
                 "--disable-component-update", "--no-first-run"):
        opts.add_argument(flag)
    opts.add_experimental_option("prefs", {"download.default_directory": str(downloads),
                                           "download.prompt_for_download": False})
    from selenium.webdriver.chrome.service import Service

    drv = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    drv.execute_cdp_cmd("Browser.setDownloadBehavior",
                        {"behavior": "allow", "downloadPath": str(downloads)})
    drv.downloads = downloads
    yield drv
    drv.quit()


def _wait_for(path: Path, timeout: float = 20.0) -> Path:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size > 0:
            return path
        time.sleep(0.1)
    raise AssertionError(f"{path} was not downloaded")


def _drag(drv, panel, kind: str, dx: int) -> tuple[float, float]:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    handle = panel.find_element(By.CSS_SELECTOR, f"g.handle[data-kind={kind}]")
    before = float(handle.get_attribute("data-value"))
    hit = handle.find_element(By.CSS_SELECTOR, ".hit")
    drv.execute_script("arguments[0].scrollIntoView({block: 'center'})", panel)
    ActionChains(drv).click_and_hold(hit).move_by_offset(dx // 2, 0).move_by_offset(
        dx - dx // 2, 0).release().perform()
    return before, float(handle.get_attribute("data-value"))


@pytest.mark.slow
def test_review_drag_download_and_reanalyse(browser, tmp_path):
    from selenium.webdriver.common.by import By

    out = tmp_path / "review"
    code, _, err = run_cli("review", str(DEMO), "--out", str(out), "--quiet")
    assert code == 0, err
    page = out / "review.html"
    assert page.stat().st_size < 2_000_000  # 18 specimens
    assert "http://" not in page.read_text().replace("http://www.w3.org/2000/svg", "")
    browser.get(page.resolve().as_uri())
    assert browser.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "1"
    p1 = browser.find_element(By.CSS_SELECTOR, ".panel[data-specimen=S1]")
    scale = float(p1.get_attribute("data-px-per-mm"))
    zero = float(p1.find_element(By.CSS_SELECTOR, "g.handle[data-kind=zero]")
                 .get_attribute("data-value"))
    s0, s1 = _drag(browser, p1, "lin_start", 40)
    e0, e1 = _drag(browser, p1, "lin_end", -30)
    # what was dragged, independently: pixels / (pixels per mm), to within one pixel
    assert s1 - s0 == pytest.approx(40 / scale, abs=1.0 / scale)
    assert e1 - e0 == pytest.approx(-30 / scale, abs=1.0 / scale)
    p2 = browser.find_element(By.CSS_SELECTOR, ".panel[data-specimen=S2]")
    browser.execute_script("arguments[0].scrollIntoView({block: 'center'})", p2)
    p2.find_element(By.CSS_SELECTOR, "[data-role=exclude]").click()
    reason = 'slipped in grip, "bone" <b>cracked</b>'
    p2.find_element(By.CSS_SELECTOR, "[data-role=reason]").send_keys(reason)
    browser.execute_script("window.scrollTo(0, 0)")
    browser.find_element(By.ID, "download").click()
    csv = _wait_for(browser.downloads / "overrides.csv")
    got = pd.read_csv(csv, dtype=str, keep_default_na=False).set_index("specimen")
    assert list(got.index) == ["S1", "S2"]
    assert float(got.loc["S1", "linear_start_mm"]) == pytest.approx(s1 - zero, abs=1e-4)
    assert float(got.loc["S1", "linear_end_mm"]) == pytest.approx(e1 - zero, abs=1e-4)
    assert got.loc["S1", "zero_mm"] == "" and got.loc["S1", "failure_mm"] == ""
    assert got.loc["S2", "exclude"] == reason

    res = tmp_path / "analysis"
    code, _, err = run_cli("analyze", str(DEMO), "--overrides", str(csv), "--out", str(res),
                           "--quiet")
    assert code == 0, err
    props = pd.read_csv(res / "properties.csv", keep_default_na=False).set_index("specimen")
    s = props.loc["S1"]
    assert s["linear_method"] == "manual"
    assert "linear_start_mm" in s["overridden"] and "linear_end_mm" in s["overridden"]
    # the fitted region is the samples inside the dragged range (100 Hz: within 0.02 mm)
    assert float(got.loc["S1", "linear_start_mm"]) <= s["linear_start_mm"] \
        < float(got.loc["S1", "linear_start_mm"]) + 0.02
    assert float(got.loc["S1", "linear_end_mm"]) - 0.02 < s["linear_end_mm"] \
        <= float(got.loc["S1", "linear_end_mm"])
    assert str(props.loc["S2", "excluded"]) == "True"
    assert props.loc["S2", "exclude_reason"] == reason
    summary = pd.read_csv(res / "group_summary.csv")
    n = summary[(summary["property"] == "failure_force_N")].set_index("group")["n"]
    assert n.loc[0.003] == 5 and n.loc[0.03] == 6
    report = (res / "report.html").read_text()
    assert "&lt;b&gt;cracked&lt;/b&gt;" in report and "<b>cracked</b>" not in report
