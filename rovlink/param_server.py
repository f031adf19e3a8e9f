"""The MAVLink PARAM protocol, served from a :class:`rovcore.params.ParamRegistry`.

Kept apart from the registry so that the estimator and the controllers, which read parameters,
do not load pymavlink.
"""

from __future__ import annotations

from rovcore.params import ParamError, ParamRegistry
from rovlink.protocol import mavlink, statustext_bytes


class ParamServer:
    """Answers the MAVLink PARAM protocol from a registry.

    Parameters
    ----------
    registry : ParamRegistry
    endpoint : rovlink.endpoint.Endpoint
        Replies go out here (to every peer on a UDP listener, as ArduPilot does).

    Notes
    -----
    All values travel as MAV_PARAM_TYPE_REAL32.  A refused PARAM_SET is answered
    with a STATUSTEXT (severity WARNING) that says why, followed by PARAM_VALUE
    carrying the unchanged value, so the ground station shows what holds.
    """

    def __init__(self, registry: ParamRegistry, endpoint) -> None:
        self.registry = registry
        self.endpoint = endpoint
        self.refused = 0

    def handle(self, msg) -> bool:
        """Act on ``msg`` if it is a PARAM request for us; return whether it was."""
        kind = msg.get_type()
        if kind not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            return False
        if msg.target_system not in (0, self.endpoint.system_id):
            return False
        if kind == "PARAM_REQUEST_LIST":
            for i in range(len(self.registry)):
                self._send_value(i)
        elif kind == "PARAM_REQUEST_READ":
            name = _param_id(msg.param_id)
            if msg.param_index >= 0:
                if msg.param_index < len(self.registry):
                    self._send_value(msg.param_index)
                else:
                    self.statustext(f"PARAM index {msg.param_index} does not exist")
            elif name in self.registry:
                self._send_value(self.registry.names.index(name))
            else:
                self.statustext(f"no parameter {name!r}")
        else:
            self.set(_param_id(msg.param_id), msg.param_value)
        return True

    def set(self, name: str, value: float) -> str:
        """Set a parameter as a PARAM_SET does: a refusal is counted and said in a STATUSTEXT,
        and PARAM_VALUE tells every ground station what holds now. Returns why it was refused
        ("" if it was not)."""
        problem = ""
        try:
            self.registry.set(name, value)
        except ParamError as e:
            self.refused += 1
            problem = str(e)
            self.statustext(f"refused: {e}")
        if name in self.registry:
            self._send_value(self.registry.names.index(name))
        return problem

    def statustext(self, text: str, severity: int = mavlink.MAV_SEVERITY_WARNING) -> None:
        """Send a STATUSTEXT (UTF-8, cut to MAVLink's 50 bytes at the end of a character)."""
        self.endpoint.send(self.endpoint.mav.statustext_encode(severity, statustext_bytes(text)))

    def _send_value(self, index: int) -> None:
        name = self.registry.names[index]
        self.endpoint.send(
            self.endpoint.mav.param_value_encode(
                name.encode(), self.registry.values[name], mavlink.MAV_PARAM_TYPE_REAL32,
                len(self.registry), index,
            )
        )


def _param_id(raw) -> str:
    """param_id as a str, whether pymavlink gave bytes or str, without NUL padding."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]
