"""Screenshots of the tuning console for docs/editor.md, at 1280 and 390 px wide.

    .venv/bin/python docs/screenshots_console.py [OUT_DIR]   # default docs/images

Runs `servolink run graphs/red_object_localization.yaml --tune` in a temporary copy of
graphs/ (tests/e2e/test_dashboard_browser.Server) and photographs the console with the
system's Chromium through Playwright, as the browser tests do (pip install -e
'.[tune,browser]'; apt-get install chromium): at 1280 px a scope of the object count and
the counter together with the cursor on it; at 390 px the top of the page (the
parameters come first on a phone).
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "docs"))

from screenshots_editor import _shrink  # noqa: E402 - the same 64-colour PNGs
from tests.e2e.conftest import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.e2e.test_dashboard_browser import SAT_ROW, Server  # noqa: E402


def _wait_seconds_of_samples(page, signal: str, seconds: float) -> None:
    page.wait_for_function("([s, secs]) => { const n = document.querySelector("
                           "`.scope[data-signal=\"${s}\"]`); return n &&"
                           " +n.dataset.windowEnd - +n.dataset.samplesFrom >= secs; }",
                           arg=[signal, seconds], timeout=60_000)


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        server = Server(Path(folder))
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium_path(),
                                            args=CHROMIUM_ARGS)
                # tall enough for the first scope under the preview and the signals
                page = browser.new_page(viewport={"width": 1280, "height": 1180})
                page.goto(server.url + "/")
                page.wait_for_selector(SAT_ROW)
                scope = page.locator('.scope[data-signal="localize.count"]')
                scope.locator("select.scope-add-signal").select_option("counter.count")
                _wait_seconds_of_samples(page, "localize.count", 8.0)
                box = scope.locator("canvas").bounding_box()
                page.mouse.move(box["x"] + box["width"] * 0.7, box["y"] + 60)
                page.wait_for_selector('.scope[data-signal="localize.count"]'
                                       ' .scope-cursor:not(.hidden)')
                name = out / "console_1280.png"
                page.screenshot(path=str(name))
                _shrink(name)
                print(name)
                page.close()

                page = browser.new_page(viewport={"width": 390, "height": 844})
                page.goto(server.url + "/")
                page.wait_for_selector(SAT_ROW)
                page.wait_for_function("() => document.querySelector('#stat-fps')"
                                       ".textContent !== '–'")
                name = out / "console_390.png"
                page.screenshot(path=str(name))
                _shrink(name)
                print(name)
                page.close()
                browser.close()
        finally:
            server.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "docs" / "images")
