"""Every number field of the designer typed key by key in headless Chromium: "1.5e5", "2.5e-1",
"-3", "1e9", "abc", and "1.5e5" pasted: a typed number applies as typed, never a value nobody typed.

Each field gets two of the five texts typed, turn by turn (field j: texts j and j + 2, so every
text reaches every kind of field, a pair's element and a field shown in mm among them), and the
paste; the selected knot gets all six. (All six on every field took the suite 5 minutes of
CI for the same code path.)

The fields are text inputs (mmdesigner.numbers), so the page keeps what was typed; the value applies
once the field has been quiet for the pause (mmdesigner.settle), never a prefix on the way. For
each field and text the test records every design the tab submits: none while typing, then
either exactly the typed value (when the core accepts it — the core's own validator is the oracle)
with the field showing what was typed and nothing said, or nothing at all, one notification naming
the field and the value in force back in the field. The fields are found from the tab, so a new
parameter in the schema is tested without a line here.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from functools import partial

import numpy as np
import pytest
from mmdesigner.numbers import NumberField, PairField, parse_number
from mmdesigner.panels.contour import AUTO_OFFSET_LABEL
from mmdesigner.panels.dualarm_params import INPUT_FIELDS
from mmdesigner.settle import SETTLE_S

from mmlib.design import DesignError

from .harness import choose, idle, number_input, only_tab, wait_until

pytestmark = pytest.mark.browser

TEXTS = ("1.5e5", "2.5e-1", "-3", "1e9", "abc")
PASTED = "1.5e5"
KEY_DELAY_MS = 60


class Keys:
    """When each keystroke reached a tab's settle (server side), to tell a stalled browser."""

    def __init__(self, settle) -> None:
        self.times: list[float] = []
        self._settle, real = settle, settle.typed

        def typed(key, handler):
            self.times.append(time.monotonic())
            return real(key, handler)

        settle.typed = typed

    def stalled_since(self, t0: float) -> bool:
        """Two keystrokes after ``t0`` arrived further apart than the pause: the page held them
        back (software WebGL frames of a second on a busy machine), so a prefix met the pause."""
        ts = [t for t in self.times if t >= t0]
        return any(b - a > 0.9 * SETTLE_S for a, b in itertools.pairwise(ts))

    def close(self) -> None:
        del self._settle.typed


def retried(keys: Keys, once, again) -> None:
    """``once()`` (a typed case), typed again after ``again()`` only when it failed while the
    browser held keys back longer than the pause, never otherwise (at most twice)."""
    for attempt in range(3):
        t0 = time.monotonic()
        try:
            once()
            return
        except AssertionError:
            if attempt == 2 or not keys.stalled_since(t0):
                raise
            again()


class Recorder:
    """Notifications and submitted designs of one tab (server side), from ``start()`` on.

    ``dry``: the tab's worker is not run (what is tested is the value the typing puts in force,
    not its result; a pipeline run per keystroke case would cost the suite minutes)."""

    def __init__(self, tab, submit_attr: str, owner, worker, design=lambda x: x) -> None:
        self.tab, self.notes, self.submitted = tab, [], []
        self._owner, self._attr, self._worker = owner, submit_attr, worker
        real_notify, real_submit = tab.notify, getattr(owner, submit_attr)

        def notify(title, body, *, error=False, about=None):
            self.notes.append((title, body, error))
            real_notify(title, body, error=error, about=about)

        def submit(x, *a, **k):
            self.submitted.append(design(x))
            if self._dry and owner is worker:
                return worker.generation
            return real_submit(x, *a, **k)

        self._dry = False
        tab.notify = notify
        setattr(owner, submit_attr, submit)

    def dry(self, on: bool) -> None:
        self._dry = on
        if self._owner is self._worker:
            return  # the recording submit above is the worker's
        if on:
            self._worker.submit = lambda *a, **k: self._worker.generation
        else:
            vars(self._worker).pop("submit", None)

    def start(self) -> None:
        self.notes.clear()
        self.submitted.clear()

    def close(self) -> None:
        self.dry(False)
        del self.tab.notify
        delattr(self._owner, self._attr)


def number_fields(tab) -> list[tuple[str, NumberField, int | None]]:
    """(settle key, text field, index in its pair) of every enabled number field of the tab."""
    out = []
    for key in tab.params_panel.input_keys:
        h = tab.params_panel.handle(key)
        if isinstance(h, PairField):
            out += [(key, f, i) for i, f in enumerate(h.fields)]
        elif isinstance(h, NumberField):
            out.append((key, h, None))
    return [(k, f, i) for k, f, i in out if not f.disabled]


def type_into(page, label: str, text: str, *, paste: bool = False):
    inp = number_input(page, label)
    inp.scroll_into_view_if_needed()
    inp.click()
    page.keyboard.press("Control+A")
    page.keyboard.press("Delete")
    if paste:
        page.keyboard.insert_text(text)  # one input event with the whole text, as a paste
    else:
        page.keyboard.type(text, delay=KEY_DELAY_MS)
    return inp


def shown_number(inp) -> float:
    """The number the page's field shows (NaN while it still shows text that is none)."""
    try:
        return parse_number(inp.input_value())
    except ValueError:
        return math.nan


def quiet(tab, settle, worker) -> None:
    wait_until(lambda: not settle.pending(), 20, "the field's pause")
    wait_until(lambda: not worker.busy, 120, "an idle worker")


def outcome(tab, rec, submits: bool, said: bool, where: str) -> None:
    """Wait until the field's pause has had its effect: a submitted design, a notification, or
    (neither expected) the pause over. The server holds the text a moment before the field's
    handler starts the pause, so one look at ``pending()`` right after the text arrives can come
    too early on a busy machine."""
    if submits:
        wait_until(lambda: rec.submitted, SETTLE_S + 20, f"{where}: submitted")
    elif said:
        wait_until(lambda: rec.notes, SETTLE_S + 20, f"{where}: the refusal said")
    else:
        time.sleep(SETTLE_S + 0.2)
    quiet(tab, tab.settle, tab.worker)


def param_value(tab, key: str, i: int | None, text: str):
    """The parameters the core makes of ``text`` typed into field ``key`` (element ``i`` of a
    pair), or the DesignError / ValueError it raises."""
    spec = tab.params_panel.spec(key)
    v = parse_number(text) / spec.shown_scale
    if i is not None:
        pair = list(getattr(tab.state.params, spec.name))
        pair[i] = v
        v = tuple(pair)
    p = tab.state.params.replace(**{spec.name: v})
    p.robot(tab.robot)
    return p


def check_field(page, tab, rec, key, field, i, text, *, paste=False):
    before, shown_before = tab.state.params, field.text
    try:
        want = param_value(tab, key, i, text)
    except (DesignError, ValueError):
        want = None
    rec.start()
    inp = type_into(page, field.label, text, paste=paste)
    wait_until(lambda: field.text == text, 30, f"{text!r} on the server")
    where = f"{field.label} ← {text!r}{' (pasted)' if paste else ''}"
    outcome(tab, rec, want is not None and want != before, want is None, where)
    if want is not None and want != before:
        assert [s.params for s in rec.submitted] == [want], where  # never a prefix
        assert tab.state.params == want and rec.notes == [], (where, rec.notes)
        assert inp.input_value() == text, where
    else:
        assert rec.submitted == [] and tab.state.params == before, where
        if want is None:  # (said by the settle thread once the field is quiet)
            wait_until(lambda: rec.notes, 30, f"{where}: the refusal said")
            assert len(rec.notes) == 1 and rec.notes[0][2], (where, rec.notes)
            title, body, _ = rec.notes[0]
            spec = tab.params_panel.spec(key)
            assert spec.title.lower() in body.lower() or field.label in body, (where, body)
        wait_until(lambda: inp.input_value() == shown_before, 30, f"{where}: the value back")


def restore_in_force(tab, key: str, state) -> None:
    """Back to ``state`` and its value in the field, from the server (no typing to time)."""
    if tab.state != state:
        tab.update(lambda _st: state)
    tab.restore_input(key)
    wait_until(lambda: not tab.settle.pending(), 20, "the field quiet")


def restore(page, tab, rec, field, text: str, in_force) -> None:
    """The field's original ``text`` typed back, until ``in_force()`` (the value the tab uses)
    is that number again: the text reaches the server a moment before the field's pause starts,
    so an idle look right after it can come too early and the restore would then land inside
    the next case."""
    if field.text != text:
        type_into(page, field.label, text)
        wait_until(lambda: field.text == text, 30, "the original value on the server")
        want = parse_number(text)
        wait_until(
            lambda: math.isclose(in_force(), want, rel_tol=1e-9, abs_tol=1e-9),
            SETTLE_S + 30,
            f"{field.label}: the original value in force",
        )
        quiet(tab, tab.settle, tab.worker)
        if hasattr(tab, "contour_panel"):  # a placement places its knots in a second run
            wait_until(lambda: tab.knots_panel.knots() is not None, 60, "the knots placed")
            quiet(tab, tab.settle, tab.worker)


def test_every_parameter_field_typed_key_by_key_and_pasted(server, page):
    tab = only_tab(server)
    idle(tab)
    page.get_by_text("Parameters", exact=True).first.click()
    rec = Recorder(tab, "submit", tab.worker, tab.worker, design=lambda req: req.state)
    rec.dry(True)
    keys = Keys(tab.settle)
    st0 = tab.state
    try:
        fields = number_fields(tab)
        assert len(fields) >= 14, [f.label for _, f, _ in fields]
        for j, (key, field, i) in enumerate(fields):
            for text, paste in cases_for(j + 1):  # (Process speed: 2.5e-1 and 1e9)
                retried(
                    keys,
                    partial(check_field, page, tab, rec, key, field, i, text, paste=paste),
                    partial(restore_in_force, tab, key, st0),
                )
                restore_in_force(tab, key, st0)
    finally:
        rec.close()
        keys.close()
        tab.recompute()  # a result again for the tests that follow
        idle(tab)


PLACEMENT_FIELDS = {  # label → the placement's value the field shows
    "Offset (mm) · x": lambda pl: pl.offset_m[0] * 1e3,
    "Offset (mm) · y": lambda pl: pl.offset_m[1] * 1e3,
    "Rotation (deg)": lambda pl: pl.rotation_deg,
    "Scale": lambda pl: pl.scale,
}
CASES = [*((t, False) for t in TEXTS), (PASTED, True)]


def cases_for(j: int) -> list[tuple[str, bool]]:
    """The texts typed into the j-th field of a panel: two of the five by turns, and the paste."""
    return [(TEXTS[j % len(TEXTS)], False), (TEXTS[(j + 2) % len(TEXTS)], False), (PASTED, True)]


def check_placement(page, tab, rec, field, text: str, paste: bool) -> None:
    pl0, st0 = tab.state.placement, tab.state
    shows = PLACEMENT_FIELDS[field.label]
    rec.start()
    inp = type_into(page, field.label, text, paste=paste)
    wait_until(lambda: field.text == text, 30, "the text on the server")
    where = f"{field.label} ← {text!r}"
    wait_until(lambda: rec.submitted or rec.notes, SETTLE_S + 20, f"{where}: applied or refused")
    quiet(tab, tab.settle, tab.worker)
    assert len(rec.submitted) <= 1, where  # never a prefix on the way
    if rec.submitted:  # applied: the placement typed, nothing said
        got = shows(tab.state.placement)
        assert math.isclose(got, parse_number(text), rel_tol=1e-12, abs_tol=1e-9), (
            where,
            [s.placement for s in rec.submitted],
            rec.notes,
        )
        assert rec.notes == [] and inp.input_value() == text, (where, rec.notes)
        return
    assert tab.state.placement == pl0, where  # refused: nothing changed
    assert np.array_equal(tab.state.contour.points, st0.contour.points), where
    assert len(rec.notes) == 1 and rec.notes[0][2], (where, rec.notes)
    wait_until(
        lambda: shown_number(inp) == pytest.approx(shows(pl0)),
        30,
        f"{where}: the value in force back",
    )


def check_knot(page, tab, rec, text: str, paste: bool) -> None:
    """Knot 4's s: a typed value is kept between the knot's neighbours (said once)."""
    kp = tab.knots_panel
    ks0 = list(tab.knots_panel.knots())
    rec.start()
    type_into(page, kp.knot_s.label, text, paste=paste)
    wait_until(lambda: kp.knot_s.text == text, 30, "the text on the server")
    where = f"Knot s ← {text!r}"
    # every case here is said: "abc" refused, the others kept next to a neighbour
    wait_until(lambda: rec.notes, SETTLE_S + 20, f"{where}: said")
    quiet(tab, tab.settle, tab.worker)
    assert len(rec.submitted) <= 1, where
    if text == "abc":
        assert rec.submitted == [] and len(rec.notes) == 1, (where, rec.notes)
        return
    lo, hi = ks0[2], ks0[4]
    s = tab.knots_panel.knots()[3]
    assert lo < s < hi, where
    v = parse_number(text) * 1e-3
    if lo + 1e-3 <= v <= hi - 1e-3:
        assert s == pytest.approx(v, abs=1e-12) and rec.notes == [], where
    else:  # kept next to a neighbour and said so once (the result may add its own note)
        kept = [n for n in rec.notes if "kept" in n[0]]
        assert len(kept) == 1, (where, rec.notes)


def test_placement_and_knot_fields_typed_key_by_key_and_pasted(server, page):
    """The placement of a drawing (star.svg, an example) and the selected knot's s."""
    tab = only_tab(server)
    idle(tab)
    g0 = tab.worker.generation
    choose(page, "Example", "star.svg")
    wait_until(lambda: tab.worker.generation > g0 and tab.state.source.placeable, 30, "star")
    idle(tab)
    page.get_by_text("Placement (SVG/DXF)", exact=True).first.click()
    panel = tab.contour_panel
    page.get_by_text(AUTO_OFFSET_LABEL, exact=True).click()  # the offset typed, not automatic
    wait_until(lambda: not panel.pl_offset.disabled, 30, "the offset editable")
    quiet(tab, tab.settle, tab.worker)  # that click re-places the drawing and its knots
    wait_until(lambda: tab.knots_panel.knots() is not None, 60, "the knots placed")
    quiet(tab, tab.settle, tab.worker)
    rec = Recorder(
        tab, "submit", tab.worker, tab.worker, design=lambda req: req.state
    )  # (a placement's knots come from a run)
    keys = Keys(tab.settle)
    try:
        for j, field in enumerate([*panel.pl_offset.fields, panel.pl_rot, panel.pl_scale]):
            original = field.text
            shows = PLACEMENT_FIELDS[field.label]
            back = partial(
                restore, page, tab, rec, field, original, lambda s=shows: s(tab.state.placement)
            )
            for text, paste in cases_for(j):
                retried(keys, partial(check_placement, page, tab, rec, field, text, paste), back)
                back()
        choose(page, "Example", "paper_fig2.csv")
        wait_until(lambda: tab.knots_panel.knots() is not None and not tab.worker.busy, 60, "knots")
        choose(page, "Knot", "4")
        wait_until(lambda: tab.knots_panel.knot_sel.value == "4", 30, "knot 4 selected")
        for text, paste in CASES:
            retried(keys, partial(check_knot, page, tab, rec, text, paste), partial(idle, tab))
    finally:
        rec.close()
        keys.close()
        tab.recompute()
        idle(tab)


def check_dual(page, da, rec, attr: str, field, text: str, paste: bool) -> None:
    in_force = da.params_panel.in_force
    try:
        want = dataclasses.replace(in_force, **{attr: parse_number(text)}).to_params()
    except ValueError:
        want = None
    rec.start()
    inp = type_into(page, field.label, text, paste=paste)
    wait_until(lambda: field.text == text, 30, "the text on the server")
    where = f"{field.label} ← {text!r}"
    applies = want is not None and getattr(in_force, attr) != parse_number(text)
    outcome(da, rec, applies, want is None, where)
    if applies:
        assert rec.submitted == [want] and rec.notes == [], (where, rec.notes)
        assert getattr(da.params_panel.in_force, attr) == parse_number(text), where
        assert inp.input_value() == text, where
        return
    assert rec.submitted == [] and da.params_panel.in_force == in_force, where
    if want is None:
        assert len(rec.notes) == 1, (where, rec.notes)
    wait_until(
        lambda: shown_number(inp) == getattr(in_force, attr),
        30,
        f"{where}: the value in force back",
    )


def test_dual_arm_fields_typed_key_by_key_and_pasted(server, page):
    """The Dual arm tab's numbers: "1.5e5" typed into Stiffness K applies K = 1.5e5 N/m, the
    paper's unstable case (a half-typed 155 N/m must not apply and show "stable")."""
    tab = only_tab(server)
    da = server.sessions[tab.client.client_id].dualarm
    page.get_by_role("tab", name="Dual arm").click()
    wait_until(lambda: not da.worker.busy and da.shown is not None, 120, "a dual-arm result")
    rec = Recorder(da, "submit", da.worker, da.worker)
    rec.dry(True)
    keys = Keys(da.settle)
    try:
        numbers = [
            (k, a)
            for k, a in INPUT_FIELDS.items()
            if isinstance(da.params_panel.handle(k), NumberField)
        ]
        for j, (key, attr) in enumerate(numbers):
            field = da.params_panel.handle(key)
            original = field.text
            back = partial(
                restore,
                page,
                da,
                rec,
                field,
                original,
                partial(lambda a: getattr(da.params_panel.in_force, a), attr),
            )
            for text, paste in cases_for(j - 1):  # (1.5e5 typed into Stiffness K)
                retried(keys, partial(check_dual, page, da, rec, attr, field, text, paste), back)
                back()
    finally:
        rec.close()
        keys.close()
        page.get_by_role("tab", name="Macro-micro").click()
