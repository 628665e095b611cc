"""`mmdesigner` command line: loopback by default, a warning when binding elsewhere (no server)."""

from __future__ import annotations

from typing import ClassVar

import mmdesigner.main as am
import pytest


class FakeDesigner:
    made: ClassVar[list[tuple[str, int]]] = []

    def __init__(self, host: str, port: int, **_kw) -> None:
        FakeDesigner.made.append((host, port))
        self.port = port
        self.stopped = False

    def stop(self) -> None:
        self.stopped = True


@pytest.fixture
def fake(monkeypatch):
    FakeDesigner.made = []
    monkeypatch.setattr(am, "Designer", FakeDesigner)

    def interrupt(_s: float) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(am.time, "sleep", interrupt)
    return FakeDesigner


@pytest.mark.parametrize(
    ("host", "loop"),
    [
        ("127.0.0.1", True),
        ("127.5.6.7", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("192.168.1.4", False),
        ("::", False),
        ("", False),
        ("example.com", False),
    ],
)
def test_is_loopback(host, loop):
    assert am.is_loopback(host) is loop


def test_default_binds_loopback_without_warning(fake, capsys):
    assert am.main([]) == 0
    assert fake.made == [("127.0.0.1", 8080)]
    out, err = capsys.readouterr()
    assert "warning" not in err
    assert "http://127.0.0.1:8080/" in out


@pytest.mark.parametrize("host", ["0.0.0.0", "10.1.2.3"])
def test_binding_elsewhere_warns_about_authentication(fake, capsys, host):
    assert am.main(["--host", host, "--port", "9001"]) == 0
    assert fake.made == [(host, 9001)]
    err = capsys.readouterr().err
    assert "warning" in err and host in err and "no authentication" in err


def test_bad_port_is_a_usage_error(fake, capsys):
    with pytest.raises(SystemExit) as e:
        am.main(["--port", "eighty"])
    assert e.value.code == 2
    assert fake.made == []


@pytest.mark.parametrize("port", ["99999", "-1", "65536", "abc"])
def test_a_port_out_of_range_is_refused_at_once(port, capsys):
    """viser binds in a thread of its own, so a port it cannot bind would leave the process
    waiting after a traceback: the command line refuses it first, exit 2, naming it."""
    from mmdesigner.main import main

    with pytest.raises(SystemExit) as exc:
        main(["--port", port])
    assert exc.value.code == 2
    assert port in capsys.readouterr().err
