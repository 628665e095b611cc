"""The design kept in the browser (its localStorage): a reload or a reconnect finds it.

A new tab asks the browser for the design it saved last (:meth:`BrowserDesign.start`, on a
thread of its own) and hands it to ``load``; until the question is settled nothing is saved
(the saved design must not be overwritten by the default one), and once it is, the design in
force is saved, so a change made meanwhile is kept. After that every change is saved at once
(:meth:`BrowserDesign.save`): written on the saver's thread, the newest design winning, while the
caller waits for the write to be queued, so that whatever the person sees next travels after it.

A knot added, removed or dragged is saved right after its result instead (``after_result``), at
most :data:`SAVE_HOLD_S` later: the browser applies a batch that writes its storage at its next
3D frame, and every batch behind it waits too, so a write sent at the click held the plots of a
quick recompute back by up to a frame (hundreds of ms with software WebGL on a loaded machine).
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable

import viser

from mmlib.design import Design
from mmlib.errors import UserInputError
from mmlib.io import design_file
from mmlib.model.params import RobotParams

from .panels.job import plural
from .store import Held
from .worker import Worker

log = logging.getLogger(__name__)
SAVED_KEY = "mmdesigner.design"  # the browser's localStorage key of the design in force
RESTORE_WAIT_S = 10.0  # how long a new tab waits for each ask of the browser's saved design
RESTORE_ASKS = 3  # a browser busy loading the page can miss one ask; the design must not be lost
SAVE_WAIT_S = 2.0  # how long a change waits for its design to be queued for the browser
# a save after its result waits this long at most for the computation (from the oldest change
# not yet written), then at most SAVE_READY_S for the messages queued before it to leave
SAVE_HOLD_S = 0.15
SAVE_READY_S = 0.2
POLL_S = 0.005

Saved = tuple[Design, bool]  # the design, saved after its result
# a change saved right after its result (``save=`` of the tab's update; True: at once)
AFTER_RESULT = "after result"


def _knots(knots_s: tuple[float, ...] | None) -> str:
    """A design's knots for a notice: none chosen means the split places its own."""
    return plural(len(knots_s), "knot") if knots_s else "automatic knots"


class BrowserDesign:
    """Reads and writes one tab's design in its browser.

    ``held()``: the design in force; ``load(design)``: put the saved design in force if no
    person acted first (False: dropped); ``notify(title, body, error)``; ``internal(msg)``: a
    bug said as one; ``busy()``: a computation runs whose plots a save after its result lets go
    first; ``sent()``: the messages queued for the browser so far have left."""

    def __init__(
        self,
        client: viser.ClientHandle,
        robot: RobotParams,
        *,
        held: Callable[[], Held],
        load: Callable[[Design], bool],
        notify: Callable[[str, str, bool], None],
        internal: Callable[[str], None],
        busy: Callable[[], bool] = lambda: False,
        sent: Callable[[], bool] = lambda: True,
    ) -> None:
        self.client, self.robot = client, robot
        self._held, self._load, self._notify, self._internal = held, load, notify, internal
        self._busy, self._sent = busy, sent
        self._lock = threading.Lock()  # a leaf: guards _since only
        self._since: float | None = None  # when the oldest change not yet written was made
        self.settled = threading.Event()  # set once the browser's saved design was read
        self._closed = False
        self._saver: Worker[Saved, None] = Worker(
            self._write, lambda _r: None, name=f"mm-save-{client.client_id}"
        )
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(
            target=self._restore, daemon=True, name=f"mm-restore-{self.client.client_id}"
        )
        self._thread.start()

    def save(self, *, after_result: bool = False) -> None:
        """Save the design in force now (nothing before the restore question is settled).

        ``after_result``: without waiting, once the computation running has delivered its
        result and its messages have left (at most :data:`SAVE_HOLD_S` after the change)."""
        if self._closed or not self.settled.is_set():
            return
        h = self._held()
        with self._lock:
            if self._since is None:
                self._since = time.monotonic()
        self._saver.submit((h.state, after_result), order=h.gen)
        if not after_result:
            self._saver.wait(timeout=SAVE_WAIT_S)

    def close(self, timeout: float) -> None:
        self._closed = True
        self._saver.close(timeout=timeout)
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout)

    def _write(self, saved: Saved, progress: Callable[[float], None]) -> None:
        st, after_result = saved
        if after_result:
            self._after_result(progress)
        if self._closed:
            return
        text = design_file.to_json(st)
        with self._lock:
            self._since = None
        with contextlib.suppress(Exception):  # a tab closing meanwhile
            self.client.local_storage.set_item(SAVED_KEY, text)
            self.client.flush()

    def _after_result(self, progress: Callable[[float], None]) -> None:
        """Wait while the computation runs (at most SAVE_HOLD_S after the oldest unwritten
        change), then until the messages queued so far have left (at most SAVE_READY_S). A
        newer save supersedes this one (``progress`` raises)."""
        with self._lock:
            since = time.monotonic() if self._since is None else self._since
        self._wait_while(self._busy, since + SAVE_HOLD_S, progress)
        self._wait_while(lambda: not self._sent(), time.monotonic() + SAVE_READY_S, progress)

    def _wait_while(
        self, cond: Callable[[], bool], until: float, progress: Callable[[float], None]
    ) -> None:
        while not self._closed and time.monotonic() < until and cond():
            progress(0.0)
            time.sleep(POLL_S)

    def _restore(self) -> None:
        """Load the design this browser saved last (its contour, knots and parameters)."""
        try:
            text = self._ask()
            if text is None or self._closed:
                return
            st = design_file.from_json(text.encode(), self.robot)
        except (RuntimeError, TimeoutError):  # the tab gone, or a browser that never answered
            return
        except UserInputError as e:  # (a file of an older or damaged format)
            if not self._closed:
                self._notify("Saved design not restored", str(e), True)
            return
        except Exception as e:
            log.exception("restoring the saved design failed")
            self._internal(f"the saved design could not be restored ({e})")
            return
        finally:
            self.settled.set()  # from now on, changes are saved
            self.save()  # (what a person changed meanwhile)
        if not self._load(st):
            self._notify(
                "Saved design not restored",
                "the design was changed before this browser's saved one arrived: yours stays",
                False,
            )
            return
        what = (
            f"a job of {plural(len(st.contours), 'contour')} (contour {st.selected} in the "
            "Knots panel)"
            if st.is_job
            else f"{st.contour.name or 'contour'} with {_knots(st.knots_s)}"
        )
        self._notify(
            "Design restored",
            f"{what}, as this browser left it (New design under Export starts over)",
            False,
        )

    def _ask(self) -> str | None:
        """The browser's saved design text, asked again while a busy page lets an ask time out."""
        for _ in range(RESTORE_ASKS - 1):
            try:
                return self.client.local_storage.get_item(SAVED_KEY, timeout=RESTORE_WAIT_S)
            except TimeoutError:
                if self._closed:
                    raise
        return self.client.local_storage.get_item(SAVED_KEY, timeout=RESTORE_WAIT_S)
