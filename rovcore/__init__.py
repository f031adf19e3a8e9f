"""The core of the stack, which knows no MAVLink: every other package builds on it, and it
imports nothing of this project (the layers are in docs/architecture.md, checked by
import-linter).

- :mod:`rovcore.params` — the parameter registry and ``.param`` files, every parameter's
  definition in ``parameters.toml``; :mod:`rovcore.param_migration` — renamed parameters;
  :mod:`rovcore.jsbutton` — ArduSub's joystick button functions and the ``BTNn_FUNCTION``
  parameters
- :mod:`rovcore.vehicle` — the vehicle description (``vehicle.toml``)
- :mod:`rovcore.kinematics` — rotations and kinematics, each written once
- :mod:`rovcore.model` — Fossen's 6-DOF model (M, C, D, g, τ); :mod:`rovcore.dynamics` — its
  equation of motion fast, on floats
- :mod:`rovcore.state` — the one estimate type, filled by the estimator, read by the
  controllers
- :mod:`rovcore.world` — the pool's world file (``worlds/``) and its geometry: the
  simulator's truth and the vehicle's map; :mod:`rovcore.commands` — ``rov map``
"""


class UserError(Exception):
    """An error the user can fix: ``rov`` prints it without a traceback, a line for each of
    its lines (one per mistake)."""
