"""Video from the vehicle's camera to the station: H.264 over RTP, through PyAV's FFmpeg.

- :mod:`video.stream` — the stream's format, the sender, the webcam reader and the MAVLink
  camera component (the camera's end)
- :mod:`video.receiver` — the station's end: :class:`video.receiver.VideoReceiver`
- :mod:`video.recording` — MP4 recording of what the station shows
"""
