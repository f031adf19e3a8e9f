"""The vehicles a ground station hears: one :class:`~gcs.vehicle.VehicleState` per system id."""

from __future__ import annotations

from collections.abc import Callable

from gcs.vehicle import LogLine, VehicleState
from rovlink.protocol import COMP_GCS, mavlink


class Fleet:
    """One :class:`VehicleState` per system id, created when a vehicle is first heard.

    Parameters
    ----------
    own_sysid : int
        This ground station's system id; its own frames (in a tlog) are not a vehicle.
    """

    def __init__(self, own_sysid: int = 255) -> None:
        self.own_sysid = own_sysid
        self.vehicles: dict[int, VehicleState] = {}
        self.gcs_sysids: set[int] = {own_sysid}  #: other ground stations heard
        self.new: list[int] = []  #: sysids added since the views last looked
        self._on_log: Callable[[VehicleState, LogLine], None] | None = None
        #: called with (state, msg, t_s) after each message was applied (the alarms look)
        self.on_message: Callable[[VehicleState, object, float], None] | None = None

    def on_log(self, callback: Callable[[VehicleState, LogLine], None] | None) -> None:
        """Call ``callback(state, line)`` for every status-log line of every vehicle, those
        known now and those heard later."""
        self._on_log = callback
        for state in self.vehicles.values():
            state.on_log = callback

    def add(self, sysid: int) -> VehicleState:
        """The state of ``sysid``, created (and listed in :attr:`new`) if it is not known."""
        state = self.vehicles.get(sysid)
        if state is None:
            state = self.vehicles[sysid] = VehicleState(sysid)
            state.on_log = self._on_log
            self.new.append(sysid)
        return state

    def route(self, msg, t_s: float) -> VehicleState | None:
        """Give ``msg`` to its vehicle; return that vehicle (None for a GCS's own message)."""
        sysid = msg.get_srcSystem()
        if sysid in self.gcs_sysids:
            return None
        if msg.get_type() == "HEARTBEAT" and msg.type == mavlink.MAV_TYPE_GCS:
            if sysid not in self.vehicles:
                self.gcs_sysids.add(sysid)  # another ground station, not a vehicle
            return None
        if sysid not in self.vehicles and msg.get_srcComponent() == COMP_GCS:
            return None  # a ground station's command heard before its first heartbeat
        state = self.add(sysid)
        state.apply(msg, t_s)
        if self.on_message is not None:
            self.on_message(state, msg, t_s)
        return state

    def sent(self, msg, t_s: float) -> None:
        """Take a message this station sent at ``t_s`` (s): to its target vehicle if it has
        one and that vehicle is known, else (a broadcast) to every vehicle known
        (:meth:`VehicleState.sent`)."""
        target = getattr(msg, "target", None)  # MANUAL_CONTROL names its vehicle so
        if target is None:
            target = getattr(msg, "target_system", 0)
        if target:
            state = self.vehicles.get(target)
            if state is not None:
                state.sent(msg, t_s)
            return
        for state in self.vehicles.values():
            state.sent(msg, t_s)

    def reset(self) -> None:
        """Every vehicle back to knowing nothing (the states and their views stay)."""
        for state in self.vehicles.values():
            state.reset()
