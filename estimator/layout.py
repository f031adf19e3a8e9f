"""The error state's layout and the filter's fixed constants, shared by its modules.

The tunable numbers are parameters (:mod:`estimator.config`); these are the ones that follow
from the sensors' data sheets or from how the filter is built, each with its reason.
"""

from __future__ import annotations

import math

__all__ = ["NX", "STATE_NAMES"]

NX = 13
#: Indices into the error state: δθ (3), gyro bias (3), accelerometer bias (3), surge
#: acceleration, surge speed, depth, depth rate.
TH, BG, BA, AX, U, D, VD = 0, 3, 6, 9, 10, 11, 12
#: Names of the error-state components, in covariance order.
STATE_NAMES = ("dtheta_x", "dtheta_y", "dtheta_z", "gyro_bias_x", "gyro_bias_y", "gyro_bias_z",
               "acc_bias_x", "acc_bias_y", "acc_bias_z", "surge_acc", "surge_speed", "depth",
               "depth_rate")

#: The accelerometer's y bias is a *consider* state (Schmidt): its spread is carried in the
#: covariance, so the roll's spread holds it, but no update moves it or shrinks it. Nothing
#: in flight tells it from the roll (gravity's y share) but the model's r u, sideslip and
#: sway terms, and those are what a reversed lateral or a tumble gets wrong: learned from
#: them, bias and roll came out 0.12 m/s² and 0.8° off together, and the compass's tilt
#: compensation turned that into 2.5° of heading for good. The level calibration
#: (EKF_ACC_BY) is what sets it.
CONSIDER = BA + 1

PI = math.pi
GYRO_MAX = 35.0  # rad/s, 2000 deg/s: the MPU-6000's widest range
ACC_MAX_G = 16.0  # g, the MPU-6000's widest range
MAG_MAX = 1000.0  # µT
PRESS_MAX = 2.0e6  # Pa
DT_GAP = 0.25  # s: longer between frames is a gap; the attitude is not integrated over it
#: m/s²: more vertical acceleration than this is not the vehicle's (its thrust and buoyancy give
#: under 1 m/s²): a sample that says so is a disturbed accelerometer, not motion
VERT_ACC_MAX = 3.0
ACC_UNKNOWN = 2.0  # m/s²: vertical acceleration allowed for while the accelerometer is gated
#: s: a kind of measurement rejected this long says the state, not the sensor, is wrong (a
#: lock-out): the affected states restart from the measurements. ArduPilot's EKF3 waits several
#: seconds before it resets its height to the barometer; a depth hold on a wrong depth for that
#: long has moved the vehicle by then.
LOCKOUT_S = 0.5
#: s after a disturbed accelerometer sample during which every sample is gated: spikes and
#: shocks leave samples between them that look clean and are not.
ACC_QUIET_S = 0.25
#: per-sample weight of the running mean and variance of ‖f‖ − g (0.2 s at 100 Hz), the
#: vibration detector; vibration is declared when its spread exceeds ACC_VIB_FRACTION of ε_a.
ACC_VIB_ALPHA = 0.05
ACC_VIB_FRACTION = 0.5
ACC_RAIL_COUNTS = 32767  # |RAW_IMU count| at or beyond this: the accelerometer has clipped
ACC_DISTURBED_SAY_S = 1.0  # s: a disturbance this long is said (STATUSTEXT), shorter ones counted
#: s: the magnetometer's field off its length (ε_m) this long, with no sample in between that
#: passed, is said (a magnet, a motor's current, steel nearby); the heading meanwhile is the
#: gyro's. Shorter ones are only counted.
MAG_DISTURBED_SAY_S = 1.0
#: a pressure port gated this many times within PORT_GATED_WINDOW_S s is said (a port spiking);
#: a clean dive gates none
PORT_GATED_SAY = 5
PORT_GATED_WINDOW_S = 2.0
PORT_SAID_AGAIN_S = 10.0
#: A push (a bump against a wall, a tether snatch) is real motion, unlike spikes, a clipping
#: or vibration, and is told from them by its shape: horizontal (spikes and clipping hit the
#: vertical axis too: more than PUSH_VERT_MAX of vertical acceleration is not a push), more
#: than ε_a beyond what the model explains, and keeping its direction (within PUSH_COS of the
#: sum so far) for PUSH_MIN_SAMPLES in a row. Its integral is added to the surge speed and a
#: sway speed.
PUSH_MIN_SAMPLES = 3
PUSH_COS = 0.7  # cos 45°
PUSH_VERT_MAX = 1.0  # m/s²: the vehicle's own vertical acceleration stays under this
PUSH_SD_FRACTION = 0.3  # a pushed speed's spread, and the sway model's, as a share of it
#: The share of the laterals' summed thrust magnitude that the sway model may miss, as a 1σ
#: sway force: a lateral wired backwards in a turn pushes the vehicle sideways by the sum of
#: both (the model sees a pure moment), which is 2σ at 0.5, inside the accelerometer's 4σ
#: gate; a dead one misses half of that.
SWAY_THRUST_UNKNOWN = 0.5
#: A pressure port whose count has not changed for PRESS_FROZEN_S while the other port's moved
#: over PRESS_LIVE_COUNTS is frozen (a stuck ADC channel, a seized sensor): a live port shows
#: its noise (about 1 count), so an unchanging one is not reading. Not fused until it changes.
PRESS_FROZEN_S = 0.5
PRESS_LIVE_COUNTS = 2
DEPTH_RATE_RESET_SD = 0.3  # m/s: the depth rate's spread after a depth reset (it restarts at 0)
TRUST_REGAIN_S = 1.0  # s after a lock-out (and its reset) before the estimate is trusted again
DEPTH_SD_MAX = 0.15  # m: a depth less certain than this is not trusted (0.5 m off is diverged)
SUBMERGED_M = 0.05  # a port reading less than this much water is treated as out of the water
PD_CHECK_EVERY = 100  # frames between full positive-definiteness checks (Cholesky)
SURGE_UNAIDED_S = 2.0  # s without a pressure update before the surge model is held
LEVELLING_S = 3.0  # s after alignment with the surge model held: the vehicle starts at rest
SURGE_HELD_SD = 1e-3  # m/s² and m/s: the surge states' spread while held
SYM_EVERY = 10  # frames between symmetrizations and full finiteness checks of P
