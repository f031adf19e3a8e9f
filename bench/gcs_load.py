"""Ground-station load: CPU at 50 Hz telemetry with every plot running, and the latency from a
gamepad stick to the motor command in SITL.

    python bench/gcs_load.py [--seconds 10] [--trials 20]

Prints one ``key=value`` line per figure (docs/architecture.md, "Tests"):

``gcs_cpu_pct``
    CPU of the station's process, % of one core, with the real vehicle's telemetry (SITL +
    autopilot in real time in a child process, SONAR on: ~330 messages/s, ATTITUDE at 50 Hz),
    the vehicle's tab on screen with all five plots, the instruments and the numbers running,
    offscreen, and a (virtual) gamepad plugged in and sending.  Measured with
    ``time.process_time`` over ``--seconds`` after a 3 s warm-up.  Goal ≤ 30 %.
``gcs_frame_fps``
    Plot refreshes per second over the same window (≥ 30 wanted).
``gamepad_latency_ms``
    Median over ``--trials`` of: SDL virtual joystick moved (``SDL_JoystickSetVirtualAxis``)
    → the station reads it, sends MANUAL_CONTROL over UDP → the autopilot (armed, MANUAL, in
    the child process) sends the ROV_MOTOR_COMMAND that moves the main thruster to the SITL
    board.  Both ends are stamped with ``time.monotonic`` (one clock for every process on
    Linux); trials start at random phases against the 100 Hz board loop.  Goal ≤ 60 ms.
``gamepad_latency_p90_ms``
    The 90th percentile of the same.
``shutdown_s``, ``shutdown_sigterm_s``
    A separate ``rov gcs`` process, offscreen, up (its heartbeat heard): from Ctrl+C (SIGINT),
    or SIGTERM, to the end of the process.  Goal ≤ 1 s.

The child is this file run with ``--vehicle``; it reports each change of the main thruster's
code as a UDP datagram ``"<code> <monotonic time>"``.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


# ---- the vehicle (child process) ---------------------------------------------------------------

def run_vehicle(gcs_port: int, events_port: int, duration_s: float) -> None:
    """SITL + autopilot in real time, armed in MANUAL, telemetry to the station on UDP."""
    from autopilot.lockstep import Lockstep
    from rovlink.links import UdpTransport
    from rovlink.protocol import mavlink

    ls = Lockstep(gcs_log=False, sonar=True, start_pos_ned=(0.0, 0.0, 1.0))
    ls.heartbeats = False  # the station under test beats
    ls.ap.gcs.transport = UdpTransport("127.0.0.1", gcs_port, listen=False)
    events = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    last = {"code": None}
    send_values = ls.ap.board.send_values
    from autopilot.node import _PACK_MOTOR_COMMAND  # how the autopilot sends its command

    def board_send_values(packer, *values):
        frame = send_values(packer, *values)
        if packer is _PACK_MOTOR_COMMAND and values[1][0] != last["code"]:
            last["code"] = values[1][0]  # (seq, codes, relays, lamps): the main thruster
            events.sendto(f"{last['code']} {time.monotonic():.6f}".encode(),
                          ("127.0.0.1", events_port))
        return frame

    ls.ap.board.send_values = board_send_values
    ls.run(1.0)  # let the estimator settle, then arm where the pilot will drive
    try:
        ls.arm_now(mavlink.ROV_MODE_MANUAL)
    except RuntimeError:
        ls.ap.arm(True, force=True)
    start = time.monotonic()
    period = ls.sim.loop_dt
    k = 0
    while time.monotonic() - start < duration_s:
        k += 1
        delay = start + k * period - time.monotonic()
        if delay > 0:
            time.sleep(delay)  # pacing to the wall clock, as the real-time SITL runner does
        ls.step()


# ---- the station (this process) ----------------------------------------------------------------

def spin(app, condition, timeout_s: float) -> bool:
    """Run Qt's loop until ``condition()`` or the timeout; return whether it held."""
    from PySide6 import QtCore

    if condition():
        return True
    loop = QtCore.QEventLoop()
    poll = QtCore.QTimer()
    poll.timeout.connect(lambda: condition() and loop.quit())
    poll.start(1)
    QtCore.QTimer.singleShot(int(timeout_s * 1000), loop.quit)
    loop.exec()
    poll.stop()
    return bool(condition())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="CPU measurement window, s")
    p.add_argument("--trials", type=int, default=20, help="latency trials")
    p.add_argument("--vehicle", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--gcs-port", type=int, help=argparse.SUPPRESS)
    p.add_argument("--events-port", type=int, help=argparse.SUPPRESS)
    p.add_argument("--duration", type=float, default=120.0, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.vehicle:
        run_vehicle(args.gcs_port, args.events_port, args.duration)
        return 0

    os.environ["QT_QPA_PLATFORM"] = "offscreen"
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    from PySide6 import QtWidgets

    from gcs.app import GcsOptions, MainWindow, quiet_qt_messages
    from gcs.virtualpad import VirtualPad
    from rovlink.links import UdpTransport

    quiet_qt_messages()
    app = QtWidgets.QApplication(["gcs_load"])
    listener = UdpTransport("127.0.0.1", 0, listen=True)
    events = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    events.bind(("127.0.0.1", 0))
    events.setblocking(False)
    window = MainWindow(GcsOptions(gamepad=True), transports=[listener])
    window.show()
    vehicle = subprocess.Popen(
        [sys.executable, __file__, "--vehicle", "--gcs-port", str(listener.local_address[1]),
         "--events-port", str(events.getsockname()[1]),
         "--duration", str(args.seconds + 10 + args.trials * 1.5)], cwd=ROOT)
    code_log: list[tuple[int, float]] = []

    def read_events() -> None:
        while True:
            try:
                data = events.recv(100)
            except BlockingIOError:
                return
            code, t = data.decode().split()
            code_log.append((int(code), float(t)))

    try:
        pad = VirtualPad()
        if not spin(app, lambda: window.tab(1) is not None
                    and window.pilot_input.pad.connected, 20):
            print("gcs_load: no vehicle or no pad", file=sys.stderr)
            return 1
        window.tab_widget.setCurrentWidget(window.tab(1))
        spin(app, lambda: False, 3.0)  # warm-up: plots fill, parameters arrive

        plots = window.tab(1).plots
        frames0, cpu0, wall0 = plots.frames, time.process_time(), time.perf_counter()
        spin(app, lambda: False, args.seconds)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        print(f"gcs_cpu_pct={100 * cpu / wall:.1f}")
        print(f"gcs_frame_fps={(plots.frames - frames0) / wall:.1f}")
        sys.stdout.flush()

        latencies = []
        rng = random.Random(7)
        for _ in range(args.trials):
            read_events()
            if not spin(app, lambda: (read_events(), code_log and code_log[-1][0] == 127)[1],
                        3.0):
                print("gcs_load: the main thruster did not return to 127", file=sys.stderr)
                break
            spin(app, lambda: False, rng.uniform(0.15, 0.35))  # a random phase
            n = len(code_log)
            t0 = time.monotonic()
            pad.stick("righty", -1.0)  # full surge
            if spin(app, lambda n=n: (read_events(), any(c != 127 for c, _ in code_log[n:]))[1],
                    2.0):
                t1 = next(t for c, t in code_log[n:] if c != 127)
                latencies.append(1000 * (t1 - t0))
            pad.stick("righty", 0.0)
        if latencies:
            latencies.sort()
            p90 = latencies[min(len(latencies) - 1, int(round(0.9 * (len(latencies) - 1))))]
            print(f"gamepad_latency_ms={statistics.median(latencies):.1f}")
            print(f"gamepad_latency_p90_ms={p90:.1f}")
        else:
            print("gcs_load: no latency trial completed", file=sys.stderr)
            return 1
        pad.unplug()
        for name, sig in (("shutdown_s", signal.SIGINT), ("shutdown_sigterm_s", signal.SIGTERM)):
            seconds = shutdown_seconds(sig)
            print(f"{name}={seconds:.2f}" if seconds is not None else f"{name}=nan")
        return 0
    finally:
        vehicle.terminate()
        vehicle.wait(10)
        window.shutdown()


def shutdown_seconds(sig: int) -> float | None:
    """Wall seconds from ``sig`` to the end of a running ``rov gcs`` (None: it did not end)."""
    from rovlink.endpoint import Endpoint
    from rovlink.links import UdpTransport

    vehicle = Endpoint(UdpTransport("127.0.0.1", 0, listen=True), 1, 1)
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    gcs = subprocess.Popen([sys.executable, "-m", "autopilot.cli", "gcs", "--no-gamepad",
                            "--connect", f"udpout:127.0.0.1:{vehicle.transport.local_address[1]}"],
                           cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not any(m.get_type() == "HEARTBEAT" for m in vehicle.recv(0.1)):
            if time.monotonic() > deadline:
                return None
        t0 = time.monotonic()
        gcs.send_signal(sig)
        gcs.wait(timeout=30)
        return time.monotonic() - t0
    except subprocess.TimeoutExpired:
        return None
    finally:
        if gcs.poll() is None:
            gcs.kill()
        vehicle.close()


if __name__ == "__main__":
    sys.exit(main())
