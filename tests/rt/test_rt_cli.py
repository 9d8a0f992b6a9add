"""Bad input to `pidac plant-server` and `pidac control`: one line on stderr, exit 2, nothing written."""
from __future__ import annotations

import socket

import pytest

from pidac.cli import main


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fails(capsys, argv, match):
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("pidac: error: ") and match in lines[0], cap.err


CONTROL = ["control", "--scenario", "fig7-pidac-vertical"]


@pytest.mark.parametrize("args, match", [
    (["--connect", "localhost"], "--connect must be HOST:PORT"),
    (["--connect", ":5000"], "--connect must be HOST:PORT"),
    (["--connect", "127.0.0.1:http"], "port must be an integer"),
    (["--connect", "127.0.0.1:70000"], "port must be in [1, 65535]"),
    (["--connect", "127.0.0.1:5000", "--seconds", "-1"], "--seconds must be in (0"),
    (["--connect", "127.0.0.1:5000", "--seconds", "nan"], "--seconds must be in (0"),
    (["--connect", "127.0.0.1:5000", "--on-timeout", "panic"], "invalid choice"),
    (["--connect", "127.0.0.1:5000", "--busy-wait", "x"], "--busy-wait must be a number"),
])
def test_control_rejects_bad_options(capsys, tmp_path, args, match):
    out = tmp_path / "out"
    _fails(capsys, CONTROL + args + ["--out", str(out)], match)
    assert not out.exists()


def test_control_rejects_an_unknown_scenario(capsys, tmp_path):
    out = tmp_path / "out"
    _fails(capsys, ["control", "--scenario", "no-such", "--connect", "127.0.0.1:5000", "--out", str(out)],
           "unknown scenario 'no-such'")
    assert not out.exists()


def test_control_rejects_an_out_that_is_a_file(capsys, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    _fails(capsys, CONTROL + ["--connect", "127.0.0.1:5000", "--out", str(f)], "exists and is not a folder")
    assert f.read_text() == "x"


def test_control_without_a_server_says_so_and_writes_nothing(capsys, tmp_path):
    out = tmp_path / "deep" / "out"
    _fails(capsys, CONTROL + ["--connect", f"127.0.0.1:{_free_port()}", "--out", str(out),
                              "--connect-timeout", "0.3"], "no plant server answered at 127.0.0.1:")
    assert not (tmp_path / "deep").exists()


SERVER = ["plant-server", "--scenario", "fig7-pidac-vertical"]


@pytest.mark.parametrize("args, match", [
    (["--port", "70000"], "--port must be in [0, 65535]"),
    (["--port", "-1"], "--port must be in [0, 65535]"),
    (["--port", "0", "--loss", "120"], "--loss must be in [0, 100]"),
    (["--port", "0", "--watchdog", "0"], "--watchdog must be in (0"),
    (["--port", "0", "--faults-from", "2", "--faults-until", "1"], "--faults-until must be after --faults-from"),
    (["--port", "0", "--host", "256.1.1.1"], "cannot bind 256.1.1.1:0"),
])
def test_server_rejects_bad_options(capsys, args, match):
    _fails(capsys, SERVER + args, match)


def test_server_on_a_port_in_use_says_so(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        _fails(capsys, SERVER + ["--port", str(s.getsockname()[1])], "Address already in use")
