"""`rov sitl-fault` against a running `rov sitl` process (real time, free ports)."""

import select
import subprocess
import sys
import time

import pytest
from rovtest.ports import free_udp_port

from rovlink.endpoint import Endpoint
from rovlink.links import UdpTransport

pytestmark = pytest.mark.realtime  # tools/stress_tests.sh runs these under load

ROV = [sys.executable, "-m", "autopilot.cli"]


def rov(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([*ROV, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture
def running_sitl():
    """``rov sitl`` in real time streaming its board frames to a listener of the test's;
    yields (truth address, the board listener's Endpoint)."""
    board = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 1, 1)
    truth = f"udpin:127.0.0.1:{free_udp_port()}"
    proc = subprocess.Popen([*ROV, "sitl", "--board-link",
                             f"udpout:127.0.0.1:{board.transport.local_address[1]}",
                             "--truth", truth, "--duration", "300"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("rov sitl:"), f"rov sitl did not start: {line!r}"
        yield truth, board
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
        board.close()


def leak_counts(board: Endpoint, seconds: float) -> list[int]:
    """The leak channel of the board frames that arrive over ``seconds`` wall seconds."""
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        out += [m.leak for m in board.recv(0.05) if m.get_type() == "ROV_BOARD_ANALOG"]
    return out


def test_sitl_fault_injects_a_leak_into_a_running_sitl_and_prints_the_ack(running_sitl):
    truth, board = running_sitl
    assert max(leak_counts(board, 0.5)) < 100  # dry
    out = rov("sitl-fault", "leak", "1", "--truth", truth)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "sitl 1: injected leak"
    while board.recv(0.0):  # the frames queued before the fault
        pass
    assert min(leak_counts(board, 0.5)) > 100  # wet
    out = rov("sitl-fault", "--clear", "--truth", truth)
    assert out.returncode == 0 and out.stdout.strip() == "sitl 1: cleared all faults", out.stderr


def test_unknown_fault_is_exit_2_with_the_list():
    out = rov("sitl-fault", "gremlins", "--truth", f"udpout:127.0.0.1:{free_udp_port()}")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.splitlines()[0] == "rov sitl-fault: unknown fault 'gremlins'; faults are:"
    assert "current VALUE DIRECTION" in out.stderr and "leak VALUE" in out.stderr


@pytest.mark.parametrize("args, words", [
    (("gremlins",), "unknown fault 'gremlins'; faults are:"),
    (("motor_dead", "7"), "motor_dead: bad index 7, use 0..4"),
    (("motor_dead",), "motor_dead: needs an INDEX, 0..4 (T yf yr zf zr)"),
    (("motor_dead", "two"), "INDEX must be an integer, got 'two'"),
    (("buoyancy", "nan"), "buoyancy: bad value nan"),
    (("current",), "current: needs a value"),
    (("leak", "1", "2"), "leak takes VALUE, got 1 2"),
    (("--clear", "gremlins"), "unknown fault 'gremlins'"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_is_sent(args, words, capsys):
    """In-process (``rov``'s main), for speed: the same code as the command line."""
    from autopilot.cli import main

    listener = UdpTransport("127.0.0.1", 0, listen=True)  # where a SITL would be
    try:
        code = main(["sitl-fault", *args, "--truth",
                     f"udpin:127.0.0.1:{listener.local_address[1]}"])
        err = capsys.readouterr().err
        assert code == 2
        first = err.splitlines()[0]
        assert first.startswith("rov sitl-fault: ") and words in first, err
        assert listener.read(timeout_s=0.1) == b""  # nothing injected
    finally:
        listener.close()


def test_sitl_fault_list_names_every_fault(capsys):
    from autopilot.cli import main
    from sitl.faults import NAMES

    assert main(["sitl-fault", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines[1:]] == list(NAMES)


def test_no_sitl_is_exit_1_with_a_hint(capsys):
    from autopilot.cli import main

    code = main(["sitl-fault", "leak", "--truth", f"udpout:127.0.0.1:{free_udp_port()}",
                 "--timeout", "0.3"])
    assert code == 1 and "no answer from a SITL" in capsys.readouterr().err
