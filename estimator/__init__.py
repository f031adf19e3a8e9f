"""Sensor fusion: raw board data → attitude, rates, gyro bias and depth (docs/vehicle.md,
"9. Estimator").

Pure numpy, no MAVLink and no sockets, so it runs onboard, offline on logs
(``python -m estimator.offline IN.npz OUT.npz``) and in the benchmarks. Its modules:

- :mod:`estimator.ekf` — :class:`AttitudeDepthEKF`, the filter: its formulation, state,
  configuration, the frame's sequence and the estimate;
- :mod:`estimator.prediction` — the process model: the state from one frame to the next;
- :mod:`estimator.updates` — the measurement updates (accelerometer, heading, pressure ports,
  gyro rates) and their algebra;
- :mod:`estimator.disturbances` — the accelerometer's detector, pushes, a disturbed compass,
  a frozen pressure port;
- :mod:`estimator.alignment` — alignment, the level and surface calibrations and the
  :class:`CalibrationResult` they give the filter's owner;
- :mod:`estimator.health` — :class:`Health`, :class:`SensorStats`, the numerical checks, the
  notices and whether the estimate is trusted;
- :mod:`estimator.layout` — the error state's layout (:data:`NX`, :data:`STATE_NAMES`) and
  fixed constants;
- :mod:`estimator.config` — :class:`EkfConfig`, the tuning read from the parameter registry;
- :mod:`estimator.convert` — :class:`CountsConverter`, every board count to SI (IMU,
  pressure, battery, leak);
- :mod:`estimator.calibration` — fitting the magnetometer's hard iron and motor interference;
- :mod:`estimator.localiser` — :class:`Localiser`, the horizontal position and velocity in the
  pool from the SONAR's ranges against the map (a particle filter);
- :mod:`estimator.offline` — the filter on a file of samples.

The filter's output is :class:`rovcore.state.Estimate`, re-exported here.
"""

from estimator.alignment import CalibrationResult
from estimator.config import EkfConfig
from estimator.convert import CountsConverter
from estimator.ekf import AttitudeDepthEKF
from estimator.health import Health, SensorStats
from estimator.layout import NX, STATE_NAMES
from estimator.localiser import Localiser, LocaliserConfig
from rovcore.state import Estimate

__all__ = ["AttitudeDepthEKF", "CalibrationResult", "CountsConverter", "EkfConfig", "Estimate",
           "Health", "Localiser", "LocaliserConfig", "SensorStats", "NX", "STATE_NAMES"]
