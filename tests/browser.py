"""Headless Chromium driven by Playwright, for the tests of the atlas page.

Debian's ``chromium`` (``/usr/bin/chromium``; ``.ci/run`` installs it where it is missing),
started with the flags that keep it off the network, and helpers that find a cell of a
Bokeh figure on the screen from its data coordinates.
"""

from __future__ import annotations

import os
import shutil
from contextlib import contextmanager

import pytest

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def chromium_path() -> str:
    """Chromium's path; in CI a missing browser fails the test instead of skipping it."""
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return path


@contextmanager
def browser_page(width: int = 1500, height: int = 1100):
    """A page of a fresh headless Chromium; ``page.requests`` lists every URL it asked for
    and ``page.errors`` the script errors it met."""
    playwright = pytest.importorskip("playwright.sync_api")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=FLAGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.requests, page.errors = [], []
            page.on("request", lambda r: page.requests.append(r.url))
            page.on("pageerror", lambda e: page.errors.append(str(e)))
            yield page
        finally:
            browser.close()


def wait_ready(page, timeout_ms: float = 60_000) -> None:
    """Until BokehJS has built every view of the document."""
    page.wait_for_function("() => window.rotorAtlasReady === true", timeout=timeout_ms)


# The page position (CSS pixels) of data point (x, y) of the figure named ``name``.
WHERE = """([name, x, y]) => {
  const fig = Bokeh.documents[0].get_model_by_name(name);
  const view = Bokeh.index.find_one(fig);
  const box = view.el.getBoundingClientRect();
  const sx = view.frame.x_scale.compute(x), sy = view.frame.y_scale.compute(y);
  return [box.left + sx, box.top + sy];
}"""


def screen_xy(page, figure: str, x: float, y: float) -> tuple[float, float]:
    return tuple(page.evaluate(WHERE, [figure, x, y]))


def source_data(page, name: str) -> dict:
    """The columns of the data source named ``name``, as lists."""
    return page.evaluate("""(name) => {
      const s = Bokeh.documents[0].get_model_by_name(name);
      const out = {};
      for (const k of s.data.keys ? Array.from(s.data.keys()) : Object.keys(s.data))
        out[k] = Array.from(s.data.get ? s.data.get(k) : s.data[k]);
      return out; }""", name)
