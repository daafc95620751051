"""Shared fixtures: one headless Chromium per session, a fresh page per test.

Playwright is imported inside the fixtures so that tests which need no browser still run
where it is not installed.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

# The planner's kernels run with bounds checks in the tests (numba has none by default), in
# a cache of their own so that the app never loads the slower checked build. Set before any
# test module imports numba.
os.environ.setdefault("NUMBA_BOUNDSCHECK", "1")
os.environ.setdefault(
    "NUMBA_CACHE_DIR", str(Path(__file__).resolve().parent.parent / ".pytest_cache" / "numba")
)

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Page


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    """Headless Debian Chromium; a missing browser fails the test (a skip would hide it)."""
    from browser import CHROMIUM, launch_browser
    from playwright.sync_api import sync_playwright

    if not CHROMIUM.is_file():
        pytest.fail(
            f"Chromium not found at {CHROMIUM}: `apt-get install -y chromium` "
            "(or set MEDAGV_CHROMIUM to a Chromium binary); never `playwright install`",
            pytrace=False,
        )
    with sync_playwright() as playwright:
        chromium = launch_browser(playwright)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    """A new page in its own browser context, so tests share no cookies or storage."""
    from browser import VIEWPORT

    context = browser.new_context(viewport=VIEWPORT)
    page = context.new_page()
    yield page
    context.close()
