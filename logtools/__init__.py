"""The tools on tlogs: replay to a GCS, report a dive, the thrusters' activity, and the model
fit of sysid.  They build on :mod:`rovlink` and :mod:`video`, and nothing above.

- :mod:`logtools.replay` — ``rov replay``; :mod:`logtools.report` — ``rov report``,
  which reads the log with :mod:`logtools.dive_data`;
- :mod:`logtools.activity` — the thrusters' activity (code spread, steps, reversals) and
  energy, for the evaluation and ``rov report``;
- :mod:`logtools.sysid` — the regressors, the least-squares fit and the vehicle-file
  output of ``rov sysid`` (whose log reading steps the frame stepper, so it is in
  :mod:`autopilot.offline`, with ``rov reestimate``).

Each tool is a module with ``add_arguments(parser)`` and ``run(args) -> int``, registered as a
``rov`` subcommand by :mod:`logtools.commands`.  They read logs with
:class:`rovlink.tlog.TlogReader`, which survives damage and reports it by byte offset; a tool
prints that report and carries on past the damage, and never ends in a traceback.

The logs they expect are what ``rov autopilot --tlog`` (or :class:`autopilot.lockstep.Lockstep`
with ``tlog=``) writes: the board's raw frames (RAW_IMU, ROV_BOARD_ANALOG from component
``COMP_BOARD``), the motor commands (ROV_MOTOR_COMMAND), the GCS telemetry (ROV_STATE with
source ESTIMATE, ATTITUDE, VFR_HUD, ...), and, from the SITL, ground truth (ROV_STATE with
source TRUTH).
"""
