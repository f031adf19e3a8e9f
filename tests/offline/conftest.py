"""Shared by the log tools' tests: one short lockstep dive, logged as the autopilot logs it."""

from __future__ import annotations

import pytest

from autopilot.lockstep import Lockstep
from rovlink.protocol import mavlink


@pytest.fixture(scope="session")
def dive(tmp_path_factory):
    """A 3 s lockstep dive (armed in ALT_HOLD with LQ at 1 s): the tlog's path and every message
    its GCS received live."""
    path = tmp_path_factory.mktemp("dive") / "dive.tlog"
    loop = Lockstep(gcs_log=True, tlog=path)
    loop.run(1)
    loop.arm_now(mavlink.ROV_MODE_ALT_HOLD, ctl_type=1)
    loop.run(2)
    loop.close()
    return path, loop.received
