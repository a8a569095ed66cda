"""Headless Chromium for the browser tests (Debian's chromium and chromium-driver, driven by Selenium): one driver
per test; under CI=true a missing browser fails the run instead of skipping."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
try:
    from selenium import webdriver
except ImportError:
    webdriver = None
MISSING = [name for name, found in (("chromium", CHROMIUM), ("chromedriver", DRIVER), ("selenium", webdriver))
           if not found]
if os.environ.get("CI") and MISSING:
    raise RuntimeError(f"CI must run the browser tests, but {', '.join(MISSING)} is missing: .ci/run installs "
                       "chromium and chromium-driver, the test extra selenium")
needs_browser = pytest.mark.skipif(bool(MISSING), reason=f"needs {', '.join(MISSING)} (apt-get install chromium "
                                                         "chromium-driver; pip install -e '.[test]')")


def chromium(tmp_path: Path, size: str):
    """A headless Chromium driver with a fresh profile under tmp_path and a window of `size` ("W,H" px)."""
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", f"--user-data-dir={tmp_path / 'profile'}", f"--window-size={size}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_page_load_timeout(60)
    return driver


def browser_fixture(size: str):
    """A pytest fixture named `browser`: a `chromium` driver of window `size` ("W,H" px) per test, quit after it."""
    @pytest.fixture(name="browser")
    def browser(tmp_path):
        driver = chromium(tmp_path, size)
        yield driver
        driver.quit()

    return browser
