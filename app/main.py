"""``mmdesigner``: the browser-based designer. Each browser tab gets a tab group with the
Macro-micro tab (:class:`mmdesigner.gui.DesignerTab`) and the Dual arm tab
(:class:`mmdesigner.dualarm_tab.DualArmTab`), assembled here."""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import sys
import threading
import time

import viser

from mmlib.io.drawing_read import load_parsers
from mmlib.io.robot_file import load_robot
from mmlib.model.params import RobotParams

from .dualarm_tab import SHOW_DUAL_ARM, DualArmTab
from .gui import DesignerTab
from .panels.contour import FRAME_CONTOUR, MAX_UPLOAD_BYTES

# viser tells the server nothing when a tab is opened, so the page does: a click on the "Dual
# arm" tab presses that tab's "Show the dual arm", a click on "Macro-micro" its "Frame contour"
# (each press is an ordinary GUI event; a click that does not change the tab presses nothing).
# It runs from an image's onerror: viser shows HTML as innerHTML, where a <script> would not run.
_FOLLOW_TABS_JS = (
    "if(!window.__mmTabs){window.__mmTabs=1;var part='macro';"
    "document.addEventListener('click',function(e){"
    "var t=e.target.closest&&e.target.closest('[role=tab]');if(!t)return;"
    "var n=t.textContent.trim();var want=n==='Dual arm'?'dual':n==='Macro-micro'?'macro':null;"
    "if(!want||want===part)return;part=want;"
    f"var label=want==='dual'?'{SHOW_DUAL_ARM}':'{FRAME_CONTOUR}';var k=0;"
    "(function press(){var b=[].slice.call(document.querySelectorAll('button')).find("
    "function(b){return b.textContent.trim()===label;});"
    "if(b){b.click();}else if(k++<60){setTimeout(press,50);}})();},true);}"
)
FOLLOW_TABS_HTML = f'<img src="data:," alt="" style="display:none" onerror="{_FOLLOW_TABS_JS}">'


def is_loopback(host: str) -> bool:
    if host in ("localhost", ""):
        return host == "localhost"
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


class Session:
    """What one browser tab shows: the tab group and its tabs."""

    def __init__(
        self, client: viser.ClientHandle, robot: RobotParams, *, max_upload_bytes: int
    ) -> None:
        self.tab_group = client.gui.add_tab_group()  # "Macro-micro" | "Dual arm"
        with self.tab_group.add_tab("Macro-micro", viser.Icon.TARGET):
            self.designer = DesignerTab(client, robot, max_upload_bytes=max_upload_bytes)
        designer = self.designer
        try:
            self.dualarm = DualArmTab(
                client,
                self.tab_group,
                designer.plot_tab,
                ready=lambda: designer.worker.last_result is not None,
            )
        except BaseException:  # no thread of the half-built session is left behind
            designer.close()
            raise
        try:
            client.gui.add_html(FOLLOW_TABS_HTML)
        except BaseException:
            self.close()
            raise
        self.part = "macro"  # what the 3D view and the Plots tab show: "macro" or "dual"
        self._part_lock = threading.Lock()
        designer.on_focus = lambda: self.show("macro")
        self.dualarm.on_focus = lambda: self.show("dual")

    def show(self, part: str) -> None:
        """Turn the 3D view and the Plots tab to one system (on any use of its tab's controls)."""
        with self._part_lock:
            if part == self.part:
                return
            self.part = part
        self.dualarm.set_shown(part == "dual")
        self.designer.set_shown(part == "macro")

    def begin_close(self) -> None:
        """Nothing of this session writes to the page from now on (``close`` joins its threads);
        every tab is marked first, so none writes while another's threads join."""
        for tab in (self.designer, self.dualarm):
            tab.begin_close()

    def close(self) -> None:
        self.begin_close()
        self.designer.close()
        self.dualarm.close()


class Designer:
    """The viser server and the tabs connected to it (``tabs``: the Macro-micro tab of each
    browser tab, ``sessions``: everything a browser tab shows)."""

    def __init__(
        self, host: str = "127.0.0.1", port: int = 8080, *, max_upload_bytes: int = MAX_UPLOAD_BYTES
    ) -> None:
        self.robot = load_robot()
        self.max_upload_bytes = max_upload_bytes
        self.server = viser.ViserServer(host=host, port=port, label="mmdesigner")
        self.sessions: dict[int, Session] = {}
        self._opening: set[int] = set()  # tabs being built, registered before they are
        self._lock = threading.Lock()  # the two above (a leaf: nothing is called under it)
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        threading.Thread(target=load_parsers, name="mm-parsers", daemon=True).start()

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def tabs(self) -> dict[int, DesignerTab]:
        with self._lock:
            return {k: s.designer for k, s in self.sessions.items()}

    def _connect(self, client: viser.ClientHandle) -> None:
        """Build the tab's session; a tab closed while it is built is closed once it is (its
        registration in ``_opening`` is gone then)."""
        cid = client.client_id
        with self._lock:
            self._opening.add(cid)
        # viser runs this handler on its thread pool and the disconnect handler on its event
        # loop: a tab closed at once can be gone before this starts, and its session would be
        # built for nobody and never closed. (Gone after this check: the disconnect handler
        # takes the registration, below.)
        if cid not in self.server.get_clients():
            with self._lock:
                self._opening.discard(cid)
            return
        try:
            s = Session(client, self.robot, max_upload_bytes=self.max_upload_bytes)
        except Exception:
            with self._lock:
                gone = cid not in self._opening
                self._opening.discard(cid)
            if gone:  # (building on a closed connection may fail: nothing is left of it)
                return
            raise
        with self._lock:
            keep = cid in self._opening
            self._opening.discard(cid)
            if keep:
                self.sessions[cid] = s
        if not keep:
            s.close()

    async def _disconnect(self, client: viser.ClientHandle) -> None:
        """On viser's event loop, right after the page's connection closed: its tabs stop writing
        at once (a thread of theirs writing meanwhile would queue messages nobody receives),
        then their threads are joined off the loop."""
        with self._lock:
            self._opening.discard(client.client_id)
            s = self.sessions.pop(client.client_id, None)
        if s is not None:
            s.begin_close()
            await asyncio.to_thread(s.close)

    def stop(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
            self._opening.clear()
        for s in sessions:
            s.close()
        self.server.stop()


def _port(text: str) -> int:
    """A TCP port as typed: a whole number 0–65535 (argparse says the rest, exit 2); checked
    here, since viser binds in a thread of its own whose failure would leave the process
    waiting."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"a port is 0 to 65535, got {port}")
    return port


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mmdesigner", description="Macro-micro laser robot designer")
    ap.add_argument("--host", default="127.0.0.1", help="interface to bind (default 127.0.0.1)")
    ap.add_argument("--port", type=_port, default=8080,
                    help="port, 0 to 65535 (default 8080; busy → next free; 0: any free one)")  # fmt: skip
    args = ap.parse_args(argv)
    if not is_loopback(args.host):
        print(
            f"warning: binding to {args.host}: the designer has no authentication; anyone who can "
            "reach this address can use it",
            file=sys.stderr,
        )
    d = Designer(args.host, args.port)
    print(f"mmdesigner: http://{args.host}:{d.port}/", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        d.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
