"""Shared test set-up: Qt and SDL run headless; a SITL harness for closed-loop tests."""

import os

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import pytest  # noqa: E402
from rovtest import Harness  # noqa: E402

#: Every wait of a Qt test on a condition (``qtbot.waitUntil``, and the ``wait_for`` fixture
#: built on it) allows this many times the timeout it states.  A stated timeout is how long
#: the condition may take on an idle machine; with both cores busy the station, the vehicle
#: and the test's own timers run several times slower, and a timeout costs time only when the
#: condition never comes.  ``ROV_TEST_WAIT_SLACK=1`` gives the stated timeouts.
WAIT_SLACK = float(os.environ.get("ROV_TEST_WAIT_SLACK", "5"))


@pytest.fixture
def harness():
    return Harness


@pytest.fixture
def qtbot(qtbot):
    """pytest-qt's ``qtbot``, whose ``waitUntil`` allows :data:`WAIT_SLACK` × its timeout."""
    wait_until = qtbot.waitUntil

    def wait_until_with_slack(callback, *, timeout: int = 5000) -> None:
        wait_until(callback, timeout=int(timeout * WAIT_SLACK))

    qtbot.waitUntil = wait_until_with_slack
    return qtbot


#: What makes a test module slow: the closed loop in lockstep or through the SITL harness, a
#: campaign's flights, a process, the Qt station, the firmware in simavr. Its tests get the
#: ``slow`` marker; ``pytest -m "not slow"`` is the quick tier for day-to-day work (README),
#: and CI runs everything.
SLOW_SIGNS = ("Lockstep", "AutoTest", "Harness", "harness", "subprocess", "qtbot", "mv.fly",
              "simavr", "dask")


def pytest_collection_modifyitems(config, items):
    """Mark the tests of slow modules (:data:`SLOW_SIGNS`) and the real-time ones ``slow``."""
    slow_modules: dict[str, bool] = {}
    for item in items:
        path = str(item.path)
        if path not in slow_modules:
            text = item.path.read_text(encoding="utf-8")
            slow_modules[path] = any(sign in text for sign in SLOW_SIGNS)
        if slow_modules[path] or item.get_closest_marker("realtime"):
            item.add_marker(pytest.mark.slow)
