"""The onboard node and everything that composes the stack: the top layer.

The node (it runs on the onboard PC):

- :mod:`autopilot.node` — the :class:`~autopilot.node.Autopilot`: links, the frame loop,
  arming and modes;
- :mod:`autopilot.frame` — the frame stepper: one board frame's counts and the motor codes
  last sent → motor model → estimator → the controllers' feedback and health;
- :mod:`autopilot.reference` — the mode and every reference (the plug-in point for onboard
  trajectory generation); :mod:`autopilot.failsafe` — the failsafe table;
- :mod:`autopilot.gcs_messages` — what the ground stations send (commands, sticks,
  references, calibrations); :mod:`autopilot.telemetry` — what goes to them;
- :mod:`autopilot.persistence` — the ``.param`` file (MAVLink 2 signing: :mod:`rovlink.signing`,
  shared with the station).

What composes the whole stack (the only modules here that may import ``sitl`` or ``gcs``,
named in the import contracts of ``pyproject.toml``):

- :mod:`autopilot.lockstep` — SITL, node and a GCS endpoint in one process, deterministic;
- :mod:`autopilot.demo` — ``rov demo``: the headless scripted dive, or the live stack;
- :mod:`autopilot.offline` — the log tools that step the frame stepper: ``rov reestimate``
  and ``rov sysid``'s log reading, and the excitation flights that make sysid logs.

The ``rov`` command: :mod:`autopilot.cli` (the registry of every package's subcommands) and
:mod:`autopilot.commands` (``rov autopilot``, ``rov demo``).
"""
