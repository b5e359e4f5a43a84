"""The tuning console when its server goes away (issue 19): a restart on the same address
and a Stop from the page, in a real headless Chromium. Each test has its own server (it
ends it); see test_console_browser.py for the rest of Part 2's list.
"""
from __future__ import annotations

import pytest

from tests.e2e.test_dashboard_browser import SAT_ROW, Server, _open

pytestmark = pytest.mark.browser

HFOV = '.param[data-names="localize.hfov_deg"]'


def _real(problems: list[str]) -> list[str]:
    """Page problems, less the refused connections of a server that is down (expected)."""
    return [p for p in problems if "ERR_CONNECTION_REFUSED" not in p]


def _frames(page) -> int:
    return int(page.locator("#preview").get_attribute("data-frames") or 0)


def _tick(page) -> int:
    text = page.locator("#stat-tick").inner_text()
    return int(text) if text.isdigit() else -1


def test_after_a_restart_the_page_follows_the_new_run(browser, tmp_path):
    first = Server(tmp_path)
    second = None
    page, problems = _open(browser, first.url + "/")
    try:
        page.wait_for_selector(SAT_ROW)
        # (an MJPEG <img> fires load at its first frame: one per stream)
        page.wait_for_function("() => +document.querySelector('#preview').dataset.frames >= 1")
        # an error and an old tick to go stale: hfov 500 refused, 40 ticks run
        page.locator('details[data-block="localize"] > summary').click()
        page.locator(f"{HFOV} input.num").fill("500")
        page.locator(f"{HFOV} input.num").press("Enter")
        page.wait_for_selector(f"{HFOV} .param-error:not(.hidden)")
        page.wait_for_function("() => +document.querySelector('#stat-tick').textContent >= 40")
        old_src = page.locator("#preview").get_attribute("src")

        first.close()  # the server is down: no RUNNING pill, nothing to save
        page.wait_for_function("() => document.querySelector('#run-state').textContent"
                               " === 'no server'")
        assert page.locator("#btn-save").is_disabled()
        assert page.locator("#btn-pause").is_disabled()
        assert "Lost the server" in page.locator("#banner").inner_text()
        frames_before = _frames(page)
        old_tick = _tick(page)

        second = Server(tmp_path, port=first.port)  # a new run on the same address
        new_tick = second.request("/api/stats")["tick"]
        page.wait_for_function("() => document.querySelector('#last-ack').textContent"
                               " === 'a new run: no changes sent to it yet'", timeout=30_000)
        page.wait_for_function("() => document.querySelector('#run-state').textContent"
                               " === 'running'")
        assert page.locator(f"{HFOV} .param-error:not(.hidden)").count() == 0
        assert not page.locator("#btn-save").is_disabled()
        # the tick shown is the new run's (it started again from 0), not the old one's
        page.wait_for_function("t => { const n = +document.querySelector('#stat-tick')"
                               ".textContent; return n >= t && n < t + 200; }", arg=new_tick)
        assert new_tick < old_tick
        # the live preview reconnected: a new stream, and its frames arrive
        page.wait_for_function("n => +document.querySelector('#preview').dataset.frames"
                               " >= n + 1", arg=frames_before, timeout=30_000)
        assert page.evaluate("() => document.querySelector('#preview').naturalWidth") == 320
        assert page.locator("#preview").get_attribute("src") != old_src
        assert page.locator("#banner").is_hidden()
        assert not _real(problems), problems
    finally:
        page.close()
        first.close()
        if second is not None:
            second.close()


def test_after_stop_the_page_says_the_run_ended_and_save_is_off(browser, tmp_path):
    server = Server(tmp_path)
    page, problems = _open(browser, server.url + "/")
    try:
        page.wait_for_selector(SAT_ROW)
        stop = page.locator("#btn-stop")
        stop.click()  # armed: "Really stop?"
        with page.expect_response(lambda r: r.url.endswith("/api/run")) as info:
            stop.click()
        assert info.value.json()["state"] == "stopped"
        page.wait_for_function("() => document.querySelector('#banner').textContent"
                               ".includes('The run ended')")
        assert page.locator("#btn-save").is_disabled()
        assert page.locator(f"{SAT_ROW} input.lo.num").is_disabled()
        server.process.wait(timeout=30)  # with --tune, servolink exits once stopped
        # the server is gone now: still "the run ended", never "Lost the server"
        page.wait_for_function("() => document.querySelector('#run-state').textContent"
                               " === 'ended'")
        banner = page.locator("#banner").inner_text()
        assert "The run ended" in banner and "Lost the server" not in banner
        assert page.locator("#btn-save").is_disabled()
        assert page.locator("#btn-stop").is_disabled()
        assert not _real(problems), problems
    finally:
        page.close()
        server.close()
