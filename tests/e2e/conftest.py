"""What the browser tests share: the system's Chromium (Debian's package, never a browser
Playwright downloads) through Playwright, one per module."""
import os
import shutil

import pytest

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
REQUIRED = os.environ.get("SERVOLINK_REQUIRE_BROWSER") == "1"


def missing(why: str):
    """Skip, or fail where CI requires the browser (SERVOLINK_REQUIRE_BROWSER=1)."""
    if REQUIRED:
        pytest.fail(f"{why} (SERVOLINK_REQUIRE_BROWSER=1)")
    pytest.skip(why)


def chromium_path() -> str:
    path = os.environ.get("CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    if not os.path.exists(path):
        missing("no Chromium: apt-get install -y chromium")
    return path


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing("no Playwright: pip install -e '.[browser]'")
    executable = chromium_path()
    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()
