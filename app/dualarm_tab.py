"""The designer's "Dual arm" tab (seed 001): parameters, 3D motion, plots, Fig. 4 study, export."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import viser


class DualArmTab:
    """Everything the "Dual arm" tab of one browser tab owns."""

    def __init__(
        self,
        client: viser.ClientHandle,
        tabs: Any,
        plot_panel: Any | None = None,
        *,
        ready: Callable[[], bool] | None = None,
    ) -> None:
        self.client = client
        with tabs.add_tab("Dual arm", viser.Icon.ROBOT):
            client.gui.add_markdown("Dual-arm carrying (seed 001)")

    def close(self) -> None:
        pass
