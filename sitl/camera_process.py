"""``rov camera``: the bow camera as its own process, simulated or a real webcam.

``--sim`` follows a running ``rov sitl`` through its truth channel (ROV_STATE source TRUTH for
the pose, ROV_BOARD_STATUS for the lamps), renders with :class:`sitl.camera.Camera` and
streams H.264 over RTP, as BlueOS does; the SITL never waits for it.  ``--device`` streams a
V4L2 webcam the same way.  Either way the process is MAVLink component 100 of its vehicle on
the GCS link, so a ground station can find the stream.
"""

from __future__ import annotations

import argparse
import math
import time

from rovcore import UserError

GCS_LINK_DEFAULT = "udpout:127.0.0.1:14550"  #: where `rov gcs` listens
#: The truth stops for this long (wall s): stop sending frames, so a viewer says "NO VIDEO"
#: instead of showing a frozen pool.
TRUTH_STALE_S = 1.0
COMP_CAMERA = 100  #: MAV_COMP_ID_CAMERA: the camera's MAVLink component id
HELLO_S = 1.0  #: say hello to the truth channel this often (it forgets peers after 5 s), s


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` → (320, 240); raise UserError unless both are even, 16..4096."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UserError(f"--size must be WxH in pixels, e.g. 320x240, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
        raise UserError(f"--size {text}: both sides must be even and 16..4096 pixels")
    return w, h


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``camera`` to ``rov``."""
    from sitl.commands import TRUTH_LINK_DEFAULT

    p = sub.add_parser(
        "camera", help="the bow camera: simulated (--sim) or a webcam (--device), as H.264/RTP",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description=__doc__.split("\n", 2)[2] + """
  rov camera --sim                    follow `rov sitl` on its default truth channel
  rov camera --device /dev/video0     stream a webcam
The stream goes to 127.0.0.1:PORT, by default 5600 + 2 (sysid - 1); QGroundControl's
default pipeline plays the first vehicle's.""")
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--sim", action="store_true", help="render the simulated pool")
    source.add_argument("--device", metavar="DEV", help="a V4L2 webcam, e.g. /dev/video0")
    p.add_argument("--truth", default=TRUTH_LINK_DEFAULT, metavar="ADDR",
                   help=f"--sim: the SITL's truth channel (default {TRUTH_LINK_DEFAULT})")
    p.add_argument("--gcs", default=GCS_LINK_DEFAULT, metavar="ADDR",
                   help=f"the MAVLink link of the camera component (default {GCS_LINK_DEFAULT})")
    p.add_argument("--sysid", type=int, default=1, help="the vehicle's MAVLink system id")
    p.add_argument("--port", type=int, default=None,
                   help="UDP port of the stream (default 5600 + 2 (sysid - 1))")
    p.add_argument("--host", default="127.0.0.1", help="where the stream goes")
    p.add_argument("--size", default="320x240", metavar="WxH", help="picture size, pixels")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second")
    p.add_argument("--world", default=None, help="--sim: world file (default: the pool)")
    p.add_argument("--seed", type=int, default=0, help="--sim: sensor noise seed")
    p.add_argument("--sdp", default=None, metavar="FILE", help="also write an SDP file there")
    p.add_argument("--duration", type=float, default=None, help="wall seconds to run")
    p.set_defaults(func=_camera)


def _camera(args: argparse.Namespace) -> int:
    width, height = parse_size(args.size)
    if not 1 <= args.sysid <= 255:
        raise UserError("--sysid must be 1..255")
    if not (math.isfinite(args.fps) and 1 <= args.fps <= 60):
        raise UserError("--fps must be 1..60 frames/s")
    if args.port is not None and not 1 <= args.port <= 65535:
        raise UserError("--port must be a UDP port, 1..65535")
    if args.duration is not None and not args.duration > 0:
        raise UserError("--duration must be > 0 s")
    try:
        from video import stream as video
    except ImportError as e:
        raise UserError(f"video needs video.stream and PyAV (pip install av): {e}") from None
    port = args.port if args.port is not None else video.video_port(args.sysid)

    frames = None
    if args.device:  # open the webcam first: a missing or busy one is one line, exit 2
        try:
            frames = video.open_v4l2(args.device, width, height, args.fps)
        except video.VideoError as e:
            raise UserError(str(e)) from None
    from rovlink.endpoint import Endpoint
    from rovlink.links import LinkError, client_address, open_transport

    try:
        gcs = Endpoint(open_transport(args.gcs), args.sysid, COMP_CAMERA)
    except LinkError as e:
        raise UserError(str(e)) from None
    try:
        sender = video.H264RtpSender(args.host, port, width, height, args.fps,
                                     sdp_path=args.sdp)
    except video.VideoError as e:
        gcs.close()
        raise UserError(str(e)) from None
    # --sim renders with the vehicle file's field of view, so it announces that one.
    optics = {"hfov_deg": _sim_hfov_deg()} if args.sim else {}
    component = video.CameraComponent(gcs, port, width, height, args.fps, **optics)
    what = f"webcam {args.device}" if args.device else f"simulated, truth {args.truth}"
    print(f"rov camera: {what}, H.264/RTP to {args.host}:{port} at {width}x{height} "
          f"{args.fps:g} fps, component 100 of system {args.sysid} on {args.gcs}", flush=True)
    end = None if args.duration is None else time.monotonic() + args.duration
    try:
        if frames is not None:
            for rgb in frames:
                sender.send(rgb, t_render_s=time.time())
                component.poll(time.monotonic())
                if end is not None and time.monotonic() >= end:
                    break
            else:
                print(f"rov camera: {args.device} stopped sending frames", flush=True)
        else:
            try:
                truth = Endpoint(open_transport(client_address(args.truth)), args.sysid,
                                 COMP_CAMERA)
            except LinkError as e:
                raise UserError(str(e)) from None
            try:
                SimFollower(truth, width, height, args.world, args.seed).run(
                    sender, component, args.fps, end)
            finally:
                truth.close()
    finally:
        sender.close()
        gcs.close()
    return 0


def _sim_hfov_deg() -> float:
    """The simulated camera's horizontal field of view, degrees: the vehicle file's
    (:class:`sitl.camera.CameraConfig`), the one :class:`sitl.camera.Camera` renders with."""
    from rovcore.vehicle import VehicleFileError
    from sitl.camera import CameraConfig

    try:
        return math.degrees(CameraConfig.load().hfov)
    except VehicleFileError as e:
        raise UserError(str(e)) from None


class SimFollower:
    """Follows one SITL's truth channel and renders what the bow camera sees.

    Parameters
    ----------
    truth : rovlink.endpoint.Endpoint
        A client of the SITL's truth channel (the ``udpout:`` side).
    width, height : int
        Picture size, pixels.
    world : str, optional
        World file (default: the packaged pool); the SITL's own should be the same.
    seed : int
        Sensor noise seed.
    """

    def __init__(self, truth, width: int, height: int, world: str | None = None,
                 seed: int = 0) -> None:
        from rovcore.world import World, WorldFileError
        from sitl.camera import Camera

        try:
            world_model = World.load(world)
        except WorldFileError as e:
            raise UserError(str(e)) from None
        self.truth = truth
        self.camera = Camera(world_model, width=width, height=height, seed=seed)
        self.eta: tuple[float, ...] | None = None  #: the last pose, η (m, rad)
        self.lamps = (False, False)  #: lamp 1, lamp 2 on, as the board drives them
        self.heard_s = -math.inf  #: when the truth last came (monotonic s)
        self._hello_s = -math.inf

    def poll(self, timeout_s: float = 0.0) -> None:
        """Say hello when due and take in what the SITL sent (waits up to ``timeout_s``)."""
        from rovcore.kinematics import euler_from_quat
        from rovlink.protocol import mavlink

        now = time.monotonic()
        if now - self._hello_s >= HELLO_S:
            self._hello_s = now
            self.truth.send(self.truth.mav.heartbeat_encode(
                mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                mavlink.MAV_STATE_ACTIVE))
        for msg in self.truth.recv(timeout_s=timeout_s):
            kind = msg.get_type()
            if kind == "ROV_STATE" and msg.source == mavlink.ROV_STATE_TRUTH:
                phi, theta, psi = (float(a) for a in euler_from_quat(list(msg.q)))
                self.eta = (*(float(v) for v in msg.pos_ned), phi, theta, psi)
                self.heard_s = time.monotonic()
            elif kind == "ROV_BOARD_STATUS":
                self.lamps = (bool(msg.lamps & mavlink.ROV_LAMP_1),
                              bool(msg.lamps & mavlink.ROV_LAMP_2))

    def run(self, sender, component, fps: float, end_s: float | None = None) -> None:
        """Render and send a frame every 1/fps s while the truth is fresh, until ``end_s``
        (monotonic s; None: until interrupted)."""
        period = 1.0 / fps
        next_s = time.monotonic()
        while end_s is None or time.monotonic() < end_s:
            # Wait for the next frame's time on the truth socket: the pose is the newest.
            self.poll(timeout_s=max(0.0, next_s - time.monotonic()))
            now = time.monotonic()
            if now < next_s:
                continue
            next_s = max(next_s + period, now - period)  # behind: skip, never burst
            component.poll(now)
            if self.eta is None or now - self.heard_s > TRUTH_STALE_S:
                continue  # no SITL (yet, or any more): no frames, the viewer says so
            rgb = self.camera.render(self.eta, self.lamps)
            sender.send(rgb, t_render_s=time.time())
