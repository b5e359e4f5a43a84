"""Screenshots of the graph editor for docs/editor.md, at 1280 and 390 px wide.

    .venv/bin/python docs/screenshots_editor.py [OUT_DIR]   # default docs/images

Runs `servolink edit` on a copy of graphs/counter_primitives.yaml (in a temporary folder)
and photographs it with the system's Chromium through Playwright, as the browser tests
do (pip install -e '.[tune,browser]'; apt-get install chromium).
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.e2e.conftest import CHROMIUM_ARGS, chromium_path  # noqa: E402
from tests.e2e.test_editor_browser import EditorServer  # noqa: E402


def _shrink(path: Path) -> None:
    """64 colours are plenty for a page of flat colours: a third of the bytes (Pillow,
    which matplotlib brings; without it the PNG stays as Chromium wrote it)."""
    try:
        from PIL import Image
    except ImportError:
        return
    with Image.open(path) as image:
        small = image.convert("RGB").quantize(64)
    small.save(path, optimize=True)


def main(out: Path) -> None:
    from playwright.sync_api import sync_playwright

    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        graph = Path(folder) / "counter_primitives.yaml"
        shutil.copy(REPO / "graphs" / "counter_primitives.yaml", graph)
        server = EditorServer(graph)
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=chromium_path(),
                                            args=CHROMIUM_ARGS)
                for width, height in ((1280, 800), (390, 844)):
                    page = browser.new_page(viewport={"width": width, "height": height})
                    page.goto(server.url)
                    page.wait_for_selector("body[data-ready='1']")
                    # a block near the left edge on the phone, whose drawing scrolls
                    block, param = ("wrap", "criterion") if width > 800 else \
                        ("count", "initial")
                    page.locator(f'g.block[data-name="{block}"] rect.body').click()
                    page.wait_for_selector(f'.param[data-param="{param}"]')
                    name = f"editor_{width}.png"
                    page.screenshot(path=str(out / name), full_page=width < 800)
                    _shrink(out / name)
                    print(out / name)
                    page.close()
                browser.close()
        finally:
            server.close()


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else REPO / "docs" / "images")
