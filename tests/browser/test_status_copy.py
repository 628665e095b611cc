"""The status line's copy at the top of the plots: the control panel scrolls, and a person
editing the Parameters at its bottom still sees what the designer is doing."""

from __future__ import annotations

import pytest

from .harness import idle, only_tab, status, wait_result

pytestmark = pytest.mark.browser

COPY = "#mm-status-copy"


def _copy(page) -> dict[str, str]:
    return page.eval_on_selector(COPY, "e => Object.assign({text: e.innerText}, e.dataset)")


def _on_screen(page, selector: str) -> bool:
    """Whether the element's middle is on screen and it is the element shown there (not
    scrolled away inside its panel, nor under another)."""
    return bool(page.evaluate(
        """s => { const e = document.querySelector(s); const r = e.getBoundingClientRect();
                  const x = r.left + r.width / 2, y = r.top + r.height / 2;
                  if (y < 0 || y > innerHeight || x < 0 || x > innerWidth) return false;
                  const at = document.elementFromPoint(x, y);
                  return !!at && (at === e || e.contains(at)); }""",
        selector,
    ))  # fmt: skip


def test_the_plots_show_the_status_line_while_the_parameters_are_scrolled_to(server, page):
    tab = only_tab(server)
    start = status(page)
    assert _copy(page) == start  # the same line, data and text
    page.get_by_text("Parameters", exact=True).first.click()
    # the last field of the Parameters panel, scrolled to as a person does
    page.get_by_text("No joint stiffness", exact=True).scroll_into_view_if_needed()
    assert not _on_screen(page, "#mm-status") and _on_screen(page, COPY)
    page.get_by_text("No joint stiffness", exact=True).click()
    after = wait_result(page, int(start["gen"]))
    idle(tab)
    assert _copy(page) == after and int(after["gen"]) > int(start["gen"])
