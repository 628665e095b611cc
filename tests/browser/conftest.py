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


@pytest.fixture(scope="module")
def browser():
    if shutil.which("chromium") is None:
        pytest.skip("chromium is not installed")
    with chromium() as b:
        yield b


@pytest.fixture(scope="module")
def page(server, browser):
    """One tab shared by the module's tests (each waits for a generation newer than its start)."""
    from .harness import open_tab

    p = open_tab(browser, server.port)
    yield p
    p.close()
