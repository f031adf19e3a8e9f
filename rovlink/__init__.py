"""What every part of the ROV stack shares.

- :mod:`rovlink.protocol` — the MAVLink dialect (``dialect/rov.xml``) and its generated bindings
- :mod:`rovlink.links` — serial, UDP and in-memory transports
- :mod:`rovlink.endpoint` — MAVLink framing over a transport, with counters and tlog
- :mod:`rovlink.tlog` — tlog writing and reading
- :mod:`rovlink.heartbeat` — heartbeat sending and link monitoring
- :mod:`rovlink.params` — the parameter registry, PARAM protocol and ``.param`` files
- :mod:`rovlink.fastcodec` — pymavlink-exact packing and parsing, generated from its metadata
- :mod:`rovlink.vehicle`, :mod:`rovlink.kinematics`, :mod:`rovlink.model` — the vehicle
  description and Fossen's 6-DOF model
- :mod:`autopilot.node` — the onboard node (with :mod:`autopilot.reference`,
  :mod:`autopilot.failsafe`, :mod:`autopilot.telemetry`); :mod:`autopilot.lockstep` runs it against
  the SITL in one process
- :mod:`rovlink.offline` — the log tools: replay, reestimate, sysid, report
"""


class UserError(Exception):
    """An error the user can fix: ``rov`` prints it as one line, without a traceback."""
