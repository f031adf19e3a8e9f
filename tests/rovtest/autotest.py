"""The whole vehicle in lockstep: SITL + autopilot + a test GCS, in the style of ArduPilot's
autotest (``Tools/autotest/ardusub.py``): small domain helpers that wait in *simulated* time with
an explicit tolerance and timeout, and fail saying what was expected and what was seen.

    t = AutoTest()
    t.arm()
    t.hold_with(LQ)                              # CTL_TYPE=1, then ALT_HOLD
    t.dive_to(2.0)                               # sets the reference, waits until within 10 cm
    t.wait_depth(2.0, tol=0.05, hold_s=10, timeout_s=30)
    t.stop_heartbeats()
    t.wait(lambda: t.truth_depth() < 0.2, timeout_s=60, what="surfaced")

Where ArduPilot's autotest gives each test a clean vehicle with ``context_push()`` and
``context_pop()``, a test here starts from a new ``AutoTest`` or from a :meth:`AutoTest.fork` of
one built once (a fixture dives once; every test gets its own copy of the dived vehicle).
"""

from __future__ import annotations

import copy
import gc
import math
import struct
import threading
import types
from collections.abc import Callable, Iterator

import numpy as np

from autopilot.lockstep import Lockstep
from rovcore.kinematics import euler_from_quat
from rovlink.protocol import mavlink


class Timeout(AssertionError):
    """A wait ran out of simulated time; the message says what was expected and seen."""


class AutoTest(Lockstep):
    """SITL, autopilot and a GCS endpoint over in-memory links, with waits and GCS actions.

    Parameters
    ----------
    params : ParamRegistry, optional
    sim_config : keyword arguments for :class:`sitl.sim.SimConfig`.
    """

    def __init__(self, params=None, **sim_config) -> None:
        super().__init__(params, **sim_config)
        self.step()

    def wait(self, condition: Callable[[], bool], timeout_s: float, what: str,
             seen: Callable[[], object] | None = None) -> float:
        """Step until ``condition()`` holds; return the simulated time it took.

        Raises
        ------
        Timeout
            After ``timeout_s`` simulated seconds, saying ``what`` was expected and what was seen.
        """
        start = self.t
        while not condition():
            if self.t - start > timeout_s:
                got = f"; saw {seen()}" if seen else ""
                raise Timeout(f"expected {what} within {timeout_s:g} s{got}")
            self.step()
        return self.t - start

    def clear(self) -> None:
        """Forget the messages received so far."""
        self.received.clear()

    def fork(self) -> AutoTest:
        """An independent copy of the vehicle, its world and the GCS, as they are now.

        The copy continues exactly as this one would, and nothing done to one reaches the
        other (both checked in ``tests/sitl/test_autopilot.py``).  It is a deep copy, with
        what ``copy.deepcopy`` alone gets wrong put right:

        - pymavlink's ``struct.Struct`` cannot be copied: they are immutable, so shared;
        - a condition (the in-memory links wait on one) cannot be copied: a new one;
        - a function's closure would be shared with the original (the node's stream encoders
          are lambdas over the node): the function is copied with its cells;
        - a numpy view would become an array of its own (the EKF updates its covariance
          through views of one buffer): the views are made again on one copy of their base.

        Lists of numbers (the simulator's noise rows) are copied flat, which is faster.
        """
        if self.tlog is not None:
            raise ValueError("a vehicle that writes a tlog cannot be forked: one file, two writers")
        memo: dict[int, object] = {}
        closures = []
        for obj in reachable(self):
            if type(obj) is list and all(type(x) in _ATOMIC for x in obj):
                memo[id(obj)] = obj.copy()
            elif isinstance(obj, np.ndarray) and isinstance(obj.base, np.ndarray):
                memo[id(obj)] = _view_copy(obj, memo)
            elif isinstance(obj, struct.Struct):
                memo[id(obj)] = obj
            elif isinstance(obj, threading.Condition):
                memo[id(obj)] = threading.Condition()
            elif isinstance(obj, types.FunctionType) and obj.__closure__:
                cells = tuple(types.CellType() for _ in obj.__closure__)
                fn = types.FunctionType(obj.__code__, obj.__globals__, obj.__name__,
                                        obj.__defaults__, cells)
                fn.__kwdefaults__, fn.__qualname__ = obj.__kwdefaults__, obj.__qualname__
                memo[id(obj)] = fn
                closures.append((obj.__closure__, cells))
        twin = copy.deepcopy(self, memo)
        for old, new in closures:  # the cells, once everything they may refer to is copied
            for o, n in zip(old, new, strict=True):
                if _filled(o):
                    n.cell_contents = copy.deepcopy(o.cell_contents, memo)
        return twin

    # ---- GCS actions -----------------------------------------------------------------------

    def command(self, command: int, *params: float) -> int:
        """Send a COMMAND_LONG and wait for its COMMAND_ACK; return the result.

        The answer is the first COMMAND_ACK for ``command`` that arrives after sending it;
        ACKs of other commands are passed over.  (A COMMAND_ACK does not say which request it
        answers: an earlier request of the same command still in flight would be taken.)
        """
        start = len(self.received)
        self.send_command(command, *params)

        def ack():
            return next((m for m in self.received[start:]
                         if m.get_type() == "COMMAND_ACK" and m.command == command), None)

        self.wait(lambda: ack() is not None, 1.0, f"COMMAND_ACK for {command}")
        return ack().result

    def arm(self) -> None:
        """Arm, and fail if it is refused."""
        result = self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert result == mavlink.MAV_RESULT_ACCEPTED, f"arming refused: {self.statustexts[-3:]}"

    def set_mode(self, mode: int) -> int:
        """Ask for ``mode`` with MAV_CMD_DO_SET_MODE; return the ACK result."""
        return self.command(mavlink.MAV_CMD_DO_SET_MODE,
                            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def set_param(self, name: str, value: float) -> float:
        """PARAM_SET as a ground station sends it; wait for the PARAM_VALUE and return the value
        the vehicle reports (the old one when it refused)."""
        start = len(self.received)
        self.gcs.send(self.gcs.mav.param_set_encode(1, 1, name.encode(), value,
                                                    mavlink.MAV_PARAM_TYPE_REAL32))

        def answer():
            return next((m for m in self.received[start:] if m.get_type() == "PARAM_VALUE"
                         and m.param_id == name), None)

        self.wait(lambda: answer() is not None, 1.0, f"PARAM_VALUE {name}")
        return answer().param_value

    def hold_with(self, ctl_type: int) -> int:
        """Fly ALT_HOLD with controller ``ctl_type`` (CTL_TYPE: 0 PID, 1 LQ), as an operator
        does: the parameter, then the mode; return the mode's ACK result."""
        assert self.set_param("CTL_TYPE", ctl_type) == ctl_type
        return self.set_mode(mavlink.ROV_MODE_ALT_HOLD)

    def lq_ref(self, depth: float, pitch_deg: float = 0.0, yaw_deg: float | None = None) -> None:
        """Send a ROV_LQ_REF (yaw defaults to the current reference)."""
        yaw = self.ap.refi.refs.yaw if yaw_deg is None else math.radians(yaw_deg)
        self.gcs.send(self.gcs.mav.rov_lq_ref_encode(1, 1, math.nan, math.nan, depth,
                                                     math.radians(pitch_deg), yaw, 0.0, 0.0))

    def dec_ref(self, depth: float, pitch_deg: float = 0.0, yaw_deg: float | None = None) -> None:
        """Send a ROV_DEC_REF with angle references."""
        yaw = self.ap.refi.refs.yaw if yaw_deg is None else math.radians(yaw_deg)
        self.gcs.send(self.gcs.mav.rov_dec_ref_encode(1, 1, 0, math.radians(pitch_deg), yaw, 0.0,
                                                      0.0, 0.0, 0.0, 0.0, depth))

    def manual(self, x=0, y=0, z=500, r=0, s=0, buttons=0) -> None:
        """Send one MANUAL_CONTROL (ArduSub's scaling: z 500 = neutral; bit i of ``buttons``
        holds button i, 0-31)."""
        self.gcs.send(self.gcs.mav.manual_control_encode(1, x, y, z, r, buttons & 0xFFFF,
                                                         buttons >> 16, 0x01, s))

    def press(self, button: int, held: int = 0, **sticks) -> None:
        """Click joystick ``button`` (0-31) as a ground station does, one frame apart: a
        MANUAL_CONTROL holding only ``held``, one holding the button too, one letting it go
        (a button acts on its press, and only when the message before came in time)."""
        for buttons in (held, held | 1 << button, held):
            self.manual(buttons=buttons, **sticks)
            self.step()

    def stop_heartbeats(self) -> None:
        """The GCS goes quiet."""
        self.heartbeats = False

    def dive_to(self, depth: float, timeout_s: float = 40.0) -> float:
        """Set the depth reference of the controller flying and wait until within 10 cm."""
        if self.ap.refi.controller == mavlink.ROV_CONTROLLER_LQ:
            self.lq_ref(depth)
        else:
            self.dec_ref(depth)
        return self.wait(lambda: abs(self.truth_depth() - depth) < 0.1, timeout_s,
                         f"depth {depth:.2f} m", seen=lambda: f"{self.truth_depth():.2f} m")

    def wait_depth(self, target: float, tol: float, hold_s: float, timeout_s: float) -> None:
        """Wait until the true depth stays within ``tol`` of ``target`` for ``hold_s`` s."""
        start, held_from = self.t, None
        worst = 0.0
        while True:
            err = abs(self.truth_depth() - target)
            if err <= tol:
                held_from = self.t if held_from is None else held_from
                worst = max(worst, err)
                if self.t - held_from >= hold_s:
                    return
            else:
                held_from, worst = None, 0.0
            if self.t - start > timeout_s:
                raise Timeout(f"expected depth {target} ± {tol} m for {hold_s} s within "
                              f"{timeout_s} s; last {self.truth_depth():.3f} m")
            self.step()

    # ---- what is true ----------------------------------------------------------------------

    def truth_depth(self) -> float:
        """True depth of the CG, m."""
        return self.sim.truth().pos_ned[2]

    def truth_euler_deg(self) -> tuple[float, float, float]:
        """True roll, pitch, yaw, degrees."""
        return tuple(math.degrees(a) for a in euler_from_quat(np.array(self.sim.truth().q)))

    def last(self, kind: str):
        """The newest message of ``kind`` the GCS received, or None."""
        return next((m for m in reversed(self.received) if m.get_type() == kind), None)


_ATOMIC = frozenset({float, int, bool, complex, str, bytes, type(None)})
_OPAQUE = (type, types.ModuleType, types.CodeType, types.BuiltinFunctionType)


def reachable(root) -> Iterator[object]:
    """Every object ``root`` holds, directly or not, each once: what a deep copy copies.

    Numbers, strings and None are left out (immutable); classes, modules, code and built-ins
    are not entered; a function only through the cells of its closure (its globals are the
    module's, not the vehicle's).
    """
    seen, stack = set(), [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, _OPAQUE):
            continue
        yield obj
        if type(obj) is types.FunctionType:
            refs = [c.cell_contents for c in obj.__closure__ or () if _filled(c)]
        else:
            refs = gc.get_referents(obj)
        stack.extend(r for r in refs if type(r) not in _ATOMIC)


def _view_copy(view: np.ndarray, memo: dict) -> np.ndarray:
    """The same view of a copy of its base (one copy for all its views, kept in ``memo``)."""
    base = view.base
    while isinstance(base.base, np.ndarray):
        base = base.base
    if not (base.flags.c_contiguous or base.flags.f_contiguous):
        raise ValueError(f"cannot fork a view of a non-contiguous {base.shape} array")
    if id(base) not in memo:
        memo[id(base)] = base.copy(order="K")
    twin = memo[id(base)]
    offset = view.__array_interface__["data"][0] - base.__array_interface__["data"][0]
    out = np.ndarray(view.shape, view.dtype, buffer=twin.ravel(order="K").view(np.uint8),
                     offset=offset, strides=view.strides)
    out.flags.writeable = view.flags.writeable
    return out


def _filled(cell) -> bool:
    try:
        cell.cell_contents  # noqa: B018 - an empty cell raises
    except ValueError:
        return False
    return True
