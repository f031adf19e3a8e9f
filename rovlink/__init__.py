"""The floor of the stack: what every part shares.  It imports nothing of this project's other
packages (the layers are in docs/architecture.md and checked by import-linter).

- :mod:`rovlink.protocol` — the MAVLink dialect (``dialect/rov.xml``), its generated bindings,
  the motor layout and the mode names
- :mod:`rovlink.links` — serial, UDP and in-memory transports
- :mod:`rovlink.endpoint` — MAVLink framing over a transport, with counters and tlog;
  :mod:`rovlink.signing` — MAVLink 2 signing of the station link (the key file)
- :mod:`rovlink.fastcodec` — pymavlink-exact packing and parsing, generated from its metadata
- :mod:`rovlink.tlog` — tlog writing and reading
- :mod:`rovlink.heartbeat` — heartbeat sending and link monitoring
- :mod:`rovlink.params` — the parameter registry and ``.param`` files (no MAVLink);
  :mod:`rovlink.param_server` — the PARAM protocol
- :mod:`rovlink.vehicle`, :mod:`rovlink.kinematics`, :mod:`rovlink.model` — the vehicle
  description and Fossen's 6-DOF model; :mod:`rovlink.dynamics` — its equation of motion fast,
  on floats
- :mod:`rovlink.state` — the one estimate type, filled by the estimator, read by the controllers
- :mod:`rovlink.activity` — the thrusters' activity (code spread, steps, reversals) and energy,
  for the evaluation and ``rov report``
- :mod:`rovlink.commands` — ``rov params`` and ``rov mavgen``
- :mod:`rovlink.offline` — the log tools that need nothing above the floor: replay, report and
  sysid's regressors, fit and vehicle-file output
"""


class UserError(Exception):
    """An error the user can fix: ``rov`` prints it as one line, without a traceback."""
