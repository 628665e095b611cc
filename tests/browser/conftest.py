from __future__ import annotations

import shutil

import pytest

from .harness import chromium, designer

pytestmark = pytest.mark.browser


def pytest_collection_modifyitems(items):
    # One xdist group: under `--dist loadgroup` the browser tests run one Chromium at a time on
    # one worker while the numeric tests use the other core (two software-WebGL Chromiums on a
    # 2-core machine slowed each other to 1 s frames and made Playwright's waits time out).
    for it in items:
        if "tests/browser" in str(it.fspath):
            it.add_marker(pytest.mark.browser)
            it.add_marker(pytest.mark.xdist_group("browser"))


@pytest.fixture(scope="module")
def server():
    with designer() as d:
        yield d


@pytest.fixture(scope="session")
def browser():
    """One Chromium for the whole run (the browser tests are one xdist group): a fresh browser's
    first page compiles its WebGL pipelines in software, 15–25 s of CPU that later pages of the
    same browser mostly skip. Each page is its own context (storage apart)."""
    if shutil.which("chromium") is None:
        pytest.skip("chromium is not installed")
    with chromium() as b:
        yield b


@pytest.fixture(autouse=True, scope="module")
def _no_pages_left(browser):
    """A module's pages closed at its end (the shared browser outlives them)."""
    yield
    for ctx in list(browser.contexts):
        ctx.close()


@pytest.fixture(scope="module")
def page(server, browser):
    """One tab shared by the module's tests (each waits for a generation newer than its start)."""
    from .harness import open_tab

    p = open_tab(browser, server.port)
    yield p
    p.close()
