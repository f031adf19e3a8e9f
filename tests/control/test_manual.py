"""Manual mode (emergency surfacing: test_surface.py)."""

import math

import numpy as np
import pytest

from control.manual import ManualMixer, motor_codes
from control.types import Pilot
from rovcore.vehicle import Vehicle

VEH = Vehicle.load()


def test_manual_per_motor_and_combined():
    assert motor_codes(VEH, [1.0, -1.0, 0.0, 0.25, math.nan], 24.0).codes == [
        255, 0, 127, 127 + 64, 127]
    mixer = ManualMixer(VEH)
    out = mixer.step(Pilot(surge=1.0, heave=-0.5, yaw=0.2), 24.0)
    assert out.codes[0] > 127 and out.codes[3] < 127 and out.codes[4] < 127
    assert out.codes[1] > 127 > out.codes[2]
    tau = np.array(out.tau)
    assert tau[0] == pytest.approx(mixer.tau_max[0])  # full stick: full surge (gain applied before)
    half = np.array(mixer.step(Pilot(surge=0.5), 24.0).tau)
    assert half[0] == pytest.approx(mixer.tau_max[0] * 0.5) and not half[1:].any()
