"""The ground station: ``rov gcs`` (PySide6 + pyqtgraph, Xbox gamepad through SDL).

Start at :mod:`gcs.app` (the window and its three timers) and :mod:`gcs.vehicle` (everything
known about a vehicle, built from MAVLink messages alone).  The rest, one job per module:

- :mod:`gcs.link` — listening, heartbeats, routing by system id, commands with retries
- :mod:`gcs.vehicle` — :class:`~gcs.vehicle.VehicleState`; :mod:`gcs.fleet` — one per system id;
  :mod:`gcs.linkstats` — rate and losses
- :mod:`gcs.ringbuffer` — plot histories
- :mod:`gcs.alarms` — raised until acknowledged
- :mod:`gcs.params` — the parameters a vehicle reported, checks before a set, .param files
- :mod:`gcs.gamepad` — the SDL GameController, the (remappable) map, MANUAL_CONTROL pacing
- :mod:`gcs.virtualpad` — an SDL virtual pad for tests and benchmarks
- :mod:`gcs.pilot_input` — pad, keyboard or on-screen sticks, one MANUAL_CONTROL
- :mod:`gcs.playback` — tlogs played into the same views; :mod:`gcs.playback_bar` — its bar
- :mod:`gcs.link_state` — the top bar's link state of each vehicle
- :mod:`gcs.tab`, :mod:`gcs.widgets` — what is on screen
- :mod:`gcs.commands` — the command line

Nothing here imports onboard code: only ``rovlink``'s protocol pieces (protocol, links,
endpoint, tlog, params).
"""
