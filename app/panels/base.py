"""What a panel may use of its tab: the :class:`Tab` protocol (implemented by
:class:`mmdesigner.gui.DesignerTab`), the base of every panel (:class:`PanelBase`; the Dual arm
tab's panels, :mod:`mmdesigner.panels.dualarm_base`, are on it too), and :class:`TabBase`, what
any tab gives its panels: notifications, guarded callbacks, typed fields, the status line.

The pattern every panel follows (contour, knots, parameters, analyses, playback, export):

* ``__init__(tab)`` builds the panel's widgets (inside the folder the tab opened for it) and wires
  their callbacks through ``tab.guard`` (user errors become notifications) or ``tab.typed``
  (number fields, see :mod:`mmdesigner.settle`);
* a callback changes the design only through ``tab.update(lambda st: st.replace(...))``: the
  function gets the design in force under the tab's lock (two callbacks at once never lose an
  edit) and must not call out; it returns the new design (None: no change);
* the tab calls the panel's hooks: ``start()`` once the whole tab is built, ``design_changed()``
  after a new contour or design file, ``show_result(res)`` with each newest result (inside one
  batch of GUI messages) and ``close()`` with the tab.

A panel owns its handles; it never reaches into another panel except through the tab's attributes
named in :class:`Tab`.
"""

from __future__ import annotations

import contextlib
import html
import logging
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager
from typing import Any, Generic, Protocol, TypeVar

import viser

from mmlib.design import Design
from mmlib.errors import UserInputError
from mmlib.model.params import RobotParams

from ..pacer import Pacer
from ..plots import PlotPanel
from ..scene import SceneView
from ..settle import Action, Settle

log = logging.getLogger(__name__)
USER_ERRORS = (UserInputError,)  # bad input: named in a notification, what is in force stays
TabT = TypeVar("TabT")


class TabControls(Protocol):
    """What every tab gives its panels' controls (:class:`TabBase` implements it): its client,
    its typed fields' timers, notifications and the callbacks that wire a widget."""

    client: viser.ClientHandle
    settle: Settle

    @property
    def closed(self) -> bool: ...

    def notify(
        self, title: str, body: str, *, error: bool = False, about: str | None = None
    ) -> None: ...

    def guard(self, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        """A widget callback that skips the tab's own writes, shows the tab's system and turns
        errors into notifications."""
        ...

    def typed(
        self,
        key: str,
        apply: Callable[[], Action | None],
        restore: Action | None = None,
        *,
        at_pause: bool = True,
    ) -> Callable[[Any], None]:
        """The callback of a typed field (see :mod:`mmdesigner.settle`): ``apply()`` runs once
        the field is quiet; what it raises is one notification and ``restore()``."""
        ...


class Tab(TabControls, Protocol):
    """The Macro-micro tab a panel lives in (one browser tab's design, workers and scene)."""

    robot: RobotParams

    @property
    def state(self) -> Design:
        """The design in force (read-only; it changes through :meth:`update`)."""
        ...

    @property
    def job(self) -> Any:
        """The job's view of the design in force (:attr:`mmlib.design.Design.job`, a
        mmlib.stages.job_order.JobSpec), None for one contour."""
        ...

    pacer: Pacer
    scene: SceneView
    plots: PlotPanel

    def update(
        self, fn: Callable[[Design], Design | None], *, save: bool | str = True
    ) -> int | None:
        """Make ``fn(design in force)`` the design in force (atomically) and compute it; returns
        its generation (None: ``fn`` returned None, no change). ``save``: how it is kept in the
        browser (at once, not at all, or mmdesigner.persist.AFTER_RESULT)."""
        ...

    def sync(self) -> AbstractContextManager[None]:
        """Inside it, handle writes by this thread do not count as the user's."""
        ...

    @property
    def syncing(self) -> bool: ...

    def input_value(self, key: str, typing: str | None = None) -> Any:
        """The value of typed input ``key`` to use (the value in force while a refused one waits
        for its pause; ``typing``: the input being typed, taken as shown)."""
        ...

    # --- changes that concern several panels (the tab tells each) --------------------------
    def contour_changed(
        self, fn: Callable[[Design], Design], *, show_placement: bool = True
    ) -> None:
        """``fn(design in force)`` holds a new contour: in force, shown and computed with
        automatic knots."""
        ...

    def design_loaded(self, st: Design, *, example: bool = False) -> bool:
        """A design file replaces the whole design, of one contour or several (``example``: it
        is the reference one); True once in force."""
        ...

    def new_design(self) -> None:
        """Start over from the reference contour and the default parameters."""
        ...

    def apply_speed(self, v_m_s: float | None) -> None:
        """Make ``v_m_s`` the process speed (None: no cap) in the parameters and apply it."""
        ...

    def top_view(self) -> None:
        """Look at the contour from above with the arm out of the way."""
        ...

    # --- a drawing with several contours: a job (mmdesigner.panels.job) --------------------
    def load_job(self, contours: list[Any], fn: Callable[[Design], Design]) -> None:
        """``contours`` (two or more, automatic knots, the first selected: the one the Knots
        panel edits) become the design in force's, then ``fn(design)`` the design in force."""
        ...

    def set_job(self, **changes: Any) -> None:
        """Plan the job in force with its ``order`` or ``entries`` (auto or drawn) or its
        ``layers`` (their processes) changed."""
        ...

    def select_contour(self, i: int) -> None:
        """Make contour i of the job the one the Knots panel edits."""
        ...

    def check_size(self, name: str, content: bytes) -> None:
        """Refuse an upload larger than the tab's limit (ContourError)."""
        ...

    # --- results ----------------------------------------------------------------------------
    def wait_result(self, timeout_s: float) -> Any:
        """The newest job's JobResult once the worker is idle (None: still busy)."""
        ...

    def shown_result(self) -> Any:
        """The PipelineResult on screen (None before the first, or while a job is shown)."""
        ...

    def shown_job(self) -> Any:
        """The job's JobResult on screen (mmlib.analysis.job; None: no job shown)."""
        ...

    def shown(self) -> Any:
        """The result on screen, a run's or a job's (a mmlib.result.Result; None before the
        first)."""
        ...

    @property
    def closed(self) -> bool: ...


class PanelBase(Generic[TabT]):
    """Base of every panel: its tab (of type ``TabT``), and the hooks the tab calls (all
    optional)."""

    def __init__(self, tab: TabT) -> None:
        self.tab = tab

    def start(self) -> None:
        """The whole tab is built (start threads that use other parts of it)."""

    def show_result(self, res: Any) -> None:
        """The newest result is shown (called inside one batch of GUI messages)."""

    def close(self) -> None:
        """The tab closes (stop threads, cancel work)."""


class Panel(PanelBase[Tab]):
    """Base of the Macro-micro tab's panels (``show_result``'s ``res``: a PipelineResult with a
    simulation)."""

    def design_changed(self) -> None:
        """A new contour or design file is in force (show it)."""


class TabBase:
    """What a tab gives its panels whatever it shows (``settle``: its typed fields' timers, named
    ``settle_name``; ``on_focus``: called on any use of its controls)."""

    def __init__(self, client: viser.ClientHandle, *, settle_name: str) -> None:
        self.client = client
        self.settle = Settle(name=settle_name)
        self._tls = threading.local()  # .syncing: this thread writes handle values (see sync)
        self._closed = False
        self.on_focus: Callable[[], None] = lambda: None

    @property
    def closed(self) -> bool:
        return self._closed

    def begin_close(self) -> None:
        """Nothing of this tab writes to the page from now on; :meth:`close` joins its threads
        (a session marks all its tabs first, so none writes while another's threads join)."""
        self._closed = True

    def notify(
        self, title: str, body: str, *, error: bool = False, about: str | None = None
    ) -> None:
        self.client.add_notification(
            title, body, color="red" if error else "blue", auto_close_seconds=None if error else 6.0
        )

    def internal_error(self, msg: str) -> None:
        """A failure of the designer itself (not of the input): said as such."""
        if not self._closed:
            self.notify("Internal error", f"{msg} (a bug of the designer; see its log)", error=True)

    def guard(self, fn: Callable[[Any], None]) -> Callable[[Any], None]:
        """Skip callbacks caused by Python writing values; turn exceptions into notifications."""

        def cb(event: Any) -> None:
            if self.syncing or self._closed:
                return
            try:
                self.on_focus()
                fn(event)
            except USER_ERRORS as exc:
                self.notify("Cannot use that", str(exc), error=True)
            except Exception as exc:  # a bug, not the input: said so (what is in force stays)
                log.exception("a control's callback failed")
                self.internal_error(f"that action failed ({type(exc).__name__}: {exc})")

        return cb

    def typed(
        self,
        key: str,
        apply: Callable[[], Action | None],
        restore: Action | None = None,
        *,
        at_pause: bool = True,
    ) -> Callable[[Any], None]:
        """The callback of an input the user types into (see mmdesigner.settle): ``apply()`` uses
        the value once the input has been quiet for the pause (``at_pause`` False: at once, for
        a checkbox or a dropdown), or raises; a refused value is named once the input is quiet,
        and ``restore()`` (default: :meth:`restore_input`) goes back into the input."""

        def focused() -> Action | None:
            self.on_focus()
            try:
                return apply()  # (an action to run once the typing pauses, mmdesigner.settle)
            except USER_ERRORS:
                raise
            except Exception as exc:  # a bug, not the typed value: said so
                log.exception("applying a typed value failed")
                self.internal_error(f"the value could not be applied ({type(exc).__name__}: {exc})")
                return None

        return self.settle.field(
            key,
            focused,
            restore or (lambda: self.restore_input(key)),
            lambda title, body: self.notify(title, body, error=True, about=key),
            errors=USER_ERRORS,
            skip=lambda: self.syncing or self._closed,
            at_pause=at_pause,
        )

    def restore_input(self, key: str) -> None:
        """The value in force back into typed input ``key`` (a tab with typed inputs says how)."""
        raise NotImplementedError(key)

    @property
    def syncing(self) -> bool:
        """True while this thread writes handle values (viser then calls on_update at once, in
        the writing thread: those calls are skipped). Per thread, so a user's change handled on
        another thread at the same moment still counts."""
        return getattr(self._tls, "syncing", False)

    @contextlib.contextmanager
    def sync(self) -> Iterator[None]:
        prev, self._tls.syncing = self.syncing, True
        try:
            yield
        finally:
            self._tls.syncing = prev


def status_html(dom_id: str, data: Mapping[str, object], text: str, note: str = "") -> str:
    """A status line: ``text`` (and ``note`` below it, small) in a div ``dom_id`` whose data-*
    attributes (``data``: name → value, None as empty) are what the browser tests read."""
    a = " ".join(f'data-{k}="{"" if v is None else html.escape(str(v))}"' for k, v in data.items())
    sub = f"<br><small>{html.escape(note)}</small>" if note else ""
    return (
        f'<div id="{dom_id}" {a} style="font-size:0.85em;padding:2px 8px">'
        f"{html.escape(text)}{sub}</div>"
    )


def table_rows(rows: Sequence[tuple[str, object]]) -> str:
    """Markdown table rows ``| name | value |`` for a panel's result (its header is the caller's)."""
    return "\n".join(f"| {k} | {v} |" for k, v in rows)


class StatusLine:
    """A tab's status line at the top of the control panel, and its copy at the top of the
    plots: the control panel scrolls, and a person editing the Parameters below no longer sees
    its top. ``content`` is the line's HTML; the copy's element has its own id (the browser
    tests read the line by ``dom_id``)."""

    def __init__(self, line: Any, dom_id: str) -> None:
        self._line = line
        self._id = dom_id
        self._copy: Any = None

    def add_copy(self, handle: Any) -> None:
        self._copy = handle
        handle.content = self._copy_of(self._line.content)

    @property
    def content(self) -> str:
        return str(self._line.content)

    @content.setter
    def content(self, value: str) -> None:
        self._line.content = value
        if self._copy is not None:
            self._copy.content = self._copy_of(value)

    def _copy_of(self, value: str) -> str:
        return value.replace(f'id="{self._id}"', f'id="{self._id}-copy"', 1)
