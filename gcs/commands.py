"""``rov gcs``: the ground station (also ``python -m gcs``)."""

from __future__ import annotations

import argparse
import os
import sys

from rovcore import UserError

DESCRIPTION = """Open the ground station: one tab per vehicle (told apart by MAVLink system id),
attitude indicator, depth gauge, SONAR, live plots, numbers, controls, EMERGENCY (F12), alarms,
parameters, status log, Xbox gamepad driving and tlog playback.

Connections (pymavlink's address forms, as QGroundControl and MAVProxy write them):
  --connect udpin:0.0.0.0:14550   listen where the autopilot sends (the default, as QGC does)
                                  and answer every vehicle heard; give --connect again to
                                  listen on several addresses.
  --connect udpout:HOST:PORT      send to one vehicle at HOST:PORT instead.
  --sim-truth ADDR                a simulated vehicle's truth channel (rov sitl --truth,
                                  default udpin:127.0.0.1:14602; repeat for several SITLs):
                                  the vehicle's tab gets a Simulation page to inject faults
                                  while its SITL is heard.

Video (the bow camera, with a HUD over it; F11 shows it over the whole window):
  found by itself: a vehicle's camera (MAVLink component 100, rov camera) is asked where it
                                  streams (VIDEO_STREAM_INFORMATION); --no-video-discovery
                                  does not ask.
  --video udp:PORT                vehicle 1's stream on this port (H.264 over RTP, as BlueOS
                                  sends it; vehicle n streams to 5600 + 2(n-1) by default)
  --video /dev/video0             a webcam plugged into this PC, as vehicle 1's video
  --video 2=udp:5602              vehicle 2's (repeat --video for several vehicles); a source
                                  given here wins over what the camera says.

Gamepad: sticks and buttons go to the vehicle as QGroundControl sends them, and the vehicle's
BTNn_FUNCTION parameters (ArduSub's) decide what each button does; `rov gcs
--print-gamepad-map` prints the default map with those buttons and the way to change it;
~/.config/rov/gamepad.toml or --gamepad-map FILE changes the axes and the station's own
buttons (EMERGENCY).

Screenshots: --screenshot PATH [--after S] connects as usual, writes a PNG of the main window
after S seconds and exits (offscreen when there is no display)."""


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``gcs`` to ``rov``."""
    p = sub.add_parser("gcs", help="the ground station (Qt window; gamepad, plots, playback)",
                       description=DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(p)
    p.set_defaults(func=run)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of ``rov gcs`` (shared with ``python -m gcs``)."""
    from gcs.link import DEFAULT_CONNECT, GCS_SYSID

    p.add_argument("--connect", action="append", metavar="ADDR",
                   help=f"link address (repeatable; default {DEFAULT_CONNECT})")
    p.add_argument("--sim-truth", action="append", default=None, metavar="ADDR",
                   help="a SITL's truth channel, for the Simulation page (repeatable)")
    p.add_argument("--video", action="append", default=None, metavar="[SYSID=]SOURCE",
                   help="a vehicle's video: udp:PORT or /dev/videoN, vehicle 1's unless "
                        "SYSID= says which (repeatable)")
    p.add_argument("--no-video-discovery", action="store_true",
                   help="do not ask the vehicles' cameras where they stream")
    p.add_argument("--vehicles", default=None, metavar="N|LIST",
                   help="open tabs for system ids 1..N (or a list such as 1,3) before they are "
                        "heard; vehicles not listed still get a tab when they appear")
    p.add_argument("--sysid", type=int, default=GCS_SYSID,
                   help="this station's system id (a vehicle obeys the sticks and heartbeats "
                        "of its SYSID_MYGCS only, 255 by default)")
    p.add_argument("--tlog", default=None, metavar="PATH",
                   help="write a tlog of the live link (both directions)")
    p.add_argument("--log", default=None, metavar="FILE",
                   help="write what the status logs and the notice bar show (alarms, mode "
                        "changes and why, the vehicle's messages) to FILE, one timestamped "
                        "line each, flushed as written")
    p.add_argument("--playback", default=None, metavar="TLOG", help="open a tlog for playback")
    p.add_argument("--gamepad-map", default=None, metavar="FILE",
                   help="gamepad map (.toml or .json) over the default map")
    p.add_argument("--no-gamepad", action="store_true", help="do not use a gamepad")
    p.add_argument("--drive-with", choices=("none", "keyboard", "sticks"), default="keyboard",
                   help="what drives while no gamepad is connected (the status bar's \"drive "
                        "with\"): nothing, the keyboard (default) or the on-screen sticks")
    p.add_argument("--print-gamepad-map", action="store_true",
                   help="print the default gamepad map (a starting point for a config file)")
    p.add_argument("--screenshot", default=None, metavar="PATH",
                   help="write a PNG of the main window after --after seconds, then exit")
    p.add_argument("--after", type=float, default=2.0, metavar="S",
                   help="seconds before the screenshot (default 2)")
    p.add_argument("--size", default="1280x800", metavar="WxH", help="window size, pixels")
    p.add_argument("--signing-key", metavar="FILE",
                   help="sign the link and hear only vehicles signed with this key, as "
                        "`rov autopilot --signing-key` (64 hex digits or a phrase)")


def parse_vehicles(text: str | None) -> list[int]:
    """``"2"`` → [1, 2]; ``"1,3"`` → [1, 3].

    Raises
    ------
    UserError
        When the text is neither a count nor a list of system ids 1..254.
    """
    if not text:
        return []
    try:
        if "," in text:
            ids = [int(x) for x in text.split(",") if x.strip()]
        else:
            ids = list(range(1, int(text) + 1))
    except ValueError:
        raise UserError(f"--vehicles {text!r}: give a count (2) or system ids (1,3)") from None
    if not ids or not all(1 <= i <= 254 for i in ids):
        raise UserError(f"--vehicles {text!r}: system ids are 1..254")
    return ids


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x800"`` → (1280, 800)."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size {text!r}: write it as WIDTHxHEIGHT, e.g. 1280x800") from None
    if not (320 <= w <= 8000 and 240 <= h <= 8000):
        raise UserError(f"--size {text!r}: between 320x240 and 8000x8000")
    return w, h


def _need_display(screenshot: bool) -> None:
    """Qt aborts the process without a display; say so first, or render offscreen."""
    if os.environ.get("QT_QPA_PLATFORM") or sys.platform != "linux":
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    if screenshot:
        os.environ["QT_QPA_PLATFORM"] = "offscreen"
        return
    raise UserError("no display (DISPLAY is not set): run it on a desktop, over ssh -X, or "
                    "use --screenshot PATH to render offscreen")


def run(args: argparse.Namespace) -> int:
    """Run the ground station from ``rov gcs``'s arguments; return the exit code."""
    from gcs.gamepad import DEFAULT_MAP_TOML

    if args.print_gamepad_map:
        print(DEFAULT_MAP_TOML, end="")
        return 0
    if not 0 <= args.after <= 3600:
        raise UserError("--after must be between 0 and 3600 s")
    if not 1 <= args.sysid <= 255:
        raise UserError("--sysid must be 1..255")
    vehicles = parse_vehicles(args.vehicles)
    from gcs.camera import parse_video

    video = parse_video(args.video)
    size = parse_size(args.size)
    _need_display(args.screenshot is not None)
    key = None
    if args.signing_key:
        from rovlink.signing import load_signing_key

        try:
            key = load_signing_key(args.signing_key)
        except OSError as e:
            raise UserError(f"cannot read the signing key {args.signing_key}: "
                            f"{e.strerror or e}") from None

    from gcs.app import GcsOptions, run_station
    from gcs.link import DEFAULT_CONNECT

    options = GcsOptions(connect=args.connect or [DEFAULT_CONNECT], vehicles=vehicles,
                         sysid=args.sysid, tlog=args.tlog, log=args.log, playback=args.playback,
                         gamepad=not args.no_gamepad, gamepad_map=args.gamepad_map, size=size,
                         sim_truth=args.sim_truth or [], video=video,
                         video_discovery=not args.no_video_discovery,
                         drive_with=args.drive_with, signing_key=key)
    return run_station(options, screenshot=args.screenshot, after_s=args.after)
