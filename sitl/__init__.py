"""The simulated vehicle: it speaks the board protocol, so the autopilot cannot tell it from the
APM board.  It imports only :mod:`rovlink` (never the estimator, the controllers or the node).

- :mod:`sitl.sim` — one vehicle, loop by loop: plant, power, sensors, SONAR, faults, board
- :mod:`sitl.plant` — Fossen's model integrated with RK4 (with currents, buoyancy, collisions)
- :mod:`sitl.sensors` — raw counts as the MPU-6000, HMC5883L, ADCs produce them
- :mod:`sitl.power` — the six battery packs and the motor currents
- :mod:`sitl.board` — the board firmware's behaviour (watchdog, relays, lamps, frames);
  :mod:`sitl.firmware_board` — the real firmware in simavr in its place
- :mod:`sitl.sonar` — the SONAR (fixed beams or a scanning head, and the altimeter), cast
  against the pool (:mod:`rovcore.world`)
- :mod:`sitl.faults` — faults to inject
- :mod:`sitl.runner` — real-time and lockstep runners, and the truth channel
- :mod:`sitl.commands` — ``rov sitl``
"""
