"""A tab's notifications: an error stays on screen until a newer good result shows (then it is
past, and goes), any other closes itself after a few seconds. A refusal of a typed field
replaces that field's earlier one (the value it named is gone from the field): refusals of
one field retyped do not pile up.

Each error is tagged with the generation of the newest computation asked for when it was said;
:meth:`Notices.clear_before` removes those said before the good result's computation was asked
for, so a refusal said while that computation ran (a value typed meanwhile) stays.
"""

from __future__ import annotations

import contextlib
import threading
from typing import Any

import viser

INFO_CLOSE_S = 6.0  # a notification that is not an error closes itself after this


class Notices:
    """The notifications of one tab (thread-safe; nothing is called out under the lock)."""

    def __init__(self, client: viser.ClientHandle) -> None:
        self.client = client
        self._lock = threading.Lock()  # a leaf: guards _errors only
        # (generation asked for, what it is about or None, handle), oldest first
        self._errors: list[tuple[int, str | None, Any]] = []

    def show(
        self, title: str, body: str, *, error: bool, gen: int, about: str | None = None
    ) -> None:
        """Show a notification; an error one is kept until a result newer than ``gen``, or
        until another error ``about`` the same thing (a typed field's key) replaces it."""
        h = self.client.add_notification(
            title,
            body,
            color="red" if error else "blue",
            auto_close_seconds=None if error else INFO_CLOSE_S,
        )
        if not error:
            return
        with self._lock:
            old = [e[2] for e in self._errors if about is not None and e[1] == about]
            self._errors = [e for e in self._errors if about is None or e[1] != about]
            self._errors.append((gen, about, h))
        _remove(old)

    def clear_before(self, gen: int) -> int:
        """Remove the errors said before computation ``gen`` was asked for (a good result of
        it is shown); returns how many went."""
        with self._lock:
            old = [h for g, _a, h in self._errors if g < gen]
            self._errors = [e for e in self._errors if e[0] >= gen]
        _remove(old)
        return len(old)

    @property
    def errors(self) -> int:
        """How many error notifications are on screen (as far as the tab knows)."""
        with self._lock:
            return len(self._errors)


def _remove(handles: list[Any]) -> None:
    for h in handles:
        with contextlib.suppress(Exception):  # closed by the person, or the tab gone
            h.remove()
