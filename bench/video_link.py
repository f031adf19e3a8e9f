"""Video link cost and latency: video.stream's sender and receiver on this machine.

Streams a moving 320x240 test card at 15 frames/s for a few seconds from an
:class:`~video.stream.H264RtpSender` to a :class:`~video.receiver.VideoReceiver`
over loopback UDP and prints ``key=value`` lines:

``video_encode_ms``
    median wall time of one ``send`` (RGB to YUV, x264 encode, SEI, RTP mux), ms;
``video_link_latency_ms``, ``video_link_latency_p95_ms``
    median and 95th percentile of ``send`` called to the frame being available in
    ``latest()`` (encode, UDP, depacketise, decode, RGB conversion), ms; the painting in the
    GCS comes on top (``bench/video.py``);
``video_link_frames_lost``
    frames sent that never came out as the latest frame.

Run: ``.venv/bin/python bench/video_link.py [seconds]``
"""

from __future__ import annotations

import socket
import statistics
import sys
import time

import numpy as np

from video.receiver import VideoReceiver
from video.stream import H264RtpSender

W, H, FPS = 320, 240, 15


def free_port() -> int:
    """An even free UDP port (RTCP takes the one above), never 5600 itself."""
    while True:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1] & ~1
        s.close()
        if port != 5600:
            return port


def test_card(n: int) -> np.ndarray:
    """Ramps that move 4 pixels a frame, plus noise, so x264 has real work to do."""
    y, x = np.mgrid[0:H, 0:W]
    rgb = np.empty((H, W, 3), np.uint8)
    rgb[..., 0] = (x + 4 * n) % 256
    rgb[..., 1] = y * 255 // H
    rgb[..., 2] = ((x + y + 2 * n) // 2) % 256
    noise = np.random.default_rng(n).integers(0, 8, (H, W, 3), dtype=np.uint8)
    return rgb + noise


def main(seconds: float = 6.0) -> None:
    port = free_port()
    receiver = VideoReceiver(f"udp:{port}")
    sender = H264RtpSender("127.0.0.1", port, W, H, FPS)
    cards = [test_card(n) for n in range(30)]
    encode_ms, latency_ms = [], []
    n_frames = int(seconds * FPS)
    lost = 0
    try:
        for n in range(n_frames):
            t_render = time.time()
            sender.send(cards[n % len(cards)], t_render)
            encode_ms.append(sender.encode_ms)
            deadline = t_render + 1.0 / FPS
            while time.time() < deadline:  # poll as a GUI timer would, but every 0.5 ms
                frame = receiver.latest()
                if frame is not None and frame.t_render_s is not None \
                        and abs(frame.t_render_s - t_render) < 1e-5:
                    latency_ms.append((frame.t_received_s - t_render) * 1e3)
                    break
                time.sleep(0.0005)
            else:
                lost += 1
            time.sleep(max(0.0, deadline - time.time()))
    finally:
        sender.close()
        receiver.close()
    skip = FPS  # the first second includes the receiver's start-up
    steady = latency_ms[skip:] or latency_ms
    print(f"video_encode_ms={statistics.median(encode_ms):.2f}")
    if steady:
        print(f"video_link_latency_ms={statistics.median(steady):.1f}")
        print(f"video_link_latency_p95_ms={float(np.percentile(steady, 95)):.1f}")
    print(f"video_link_frames_lost={lost}")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 6.0)
