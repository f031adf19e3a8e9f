"""SITL + autopilot + a GCS endpoint in one process, stepped one board frame at a time.

The same pieces as a pool run — simulated board, real autopilot, MAVLink on every link — but
over in-memory links and in lockstep, so a run is deterministic and far faster than real time.
The closed-loop tests (``tests/rovtest/autotest.py``), the controller evaluation
(``bench/control_eval.py``), the loop benchmark and ``rov demo --headless`` are built on it.
"""

from __future__ import annotations

from pathlib import Path

from autopilot.node import Autopilot
from rovcore.params import ParamRegistry
from rovlink import fastcodec
from rovlink.endpoint import Endpoint
from rovlink.links import MemoryTransport
from rovlink.protocol import COMP_AUTOPILOT, COMP_BOARD, COMP_GCS, mavlink
from rovlink.tlog import TlogWriter

#: Simulated time 0 in a lockstep tlog, s since the Unix epoch (2026-01-01 00:00 UTC), so that
#: logs of simulated runs have plausible, reproducible timestamps.
SIM_EPOCH_S = 1767225600.0
_STATUSTEXT_ONLY = frozenset({mavlink.MAVLINK_MSG_ID_STATUSTEXT})
# sitl.sim's PACK_SIM_POWER, made here too: this module imports sitl only inside Lockstep.
_PACK_SIM_POWER = fastcodec.frame_packer(mavlink.MAVLink_rov_sim_power_message)


def sim_config_fields() -> frozenset[str]:
    """The names of :class:`sitl.sim.SimConfig`'s fields: the keyword arguments that
    :class:`Lockstep` passes on to the simulator (what a campaign may set by name)."""
    import dataclasses

    from sitl.sim import SimConfig  # here, like Lockstep's own import: the wiring meets sitl

    return frozenset(f.name for f in dataclasses.fields(SimConfig))


def sim_config_defaults() -> dict:
    """Each :class:`sitl.sim.SimConfig` field's default (None where it has a factory)."""
    import dataclasses

    from sitl.sim import SimConfig

    return {f.name: (None if f.default is dataclasses.MISSING else f.default)
            for f in dataclasses.fields(SimConfig)}


class Lockstep:
    """A simulated vehicle, its autopilot and one ground station.

    Parameters
    ----------
    params : ParamRegistry, optional
        The autopilot's parameters.
    gcs_log : bool
        Keep every message the GCS receives in :attr:`received`.
    truth_vehicle : Vehicle, optional
        The simulator's truth model (default ``rovcore/vehicle.toml``, perturbed by the
        ``perturb`` option); the autopilot keeps the nominal one, as on a real vehicle.
    tlog : path, optional
        Write a tlog as the onboard autopilot would (both links and its change records,
        :mod:`autopilot.changes`), stamped in simulated time
        from :data:`SIM_EPOCH_S`, plus the simulator's ground truth (ROV_STATE, source TRUTH)
        and its thrusters' power (ROV_SIM_POWER) once per frame, so that offline tools can
        compare against the truth and give the energy the thrusters drew.
    sim_config : keyword arguments for :class:`sitl.sim.SimConfig`.
    """

    GCS_SYSID = 255

    def __init__(self, params: ParamRegistry | None = None, gcs_log: bool = True,
                 tlog: str | Path | None = None, truth_vehicle=None, **sim_config) -> None:
        from sitl.sim import SimConfig, Simulation  # the wiring is the only place they meet

        board_a, board_b = MemoryTransport.pair("board")
        gcs_a, gcs_b = MemoryTransport.pair("gcs")
        sim_config.setdefault("sonar", False)
        self.sim = Simulation(Endpoint(board_a, 1, COMP_BOARD), SimConfig(**sim_config),
                              vehicle=truth_vehicle)
        self.tlog = TlogWriter(tlog, clock=lambda: SIM_EPOCH_S + self.sim.t_s) if tlog else None
        self.ap = Autopilot(Endpoint(board_b, 1, COMP_AUTOPILOT, tlog=self.tlog),
                            Endpoint(gcs_a, 1, COMP_AUTOPILOT, tlog=self.tlog), params=params,
                            pool_map=self.sim.world)
        self._truth_mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=COMP_BOARD)
        self.gcs = Endpoint(gcs_b, self.GCS_SYSID, COMP_GCS)
        self.heartbeats = True  #: the GCS sends a HEARTBEAT every simulated second
        self.autopilot_alive = True  #: False: the autopilot process is "killed"
        self.gcs_log = gcs_log
        self.received: list = []
        self.statustexts: list[tuple[float, str]] = []
        self._next_hb = 0.0

    @property
    def t(self) -> float:
        """Simulated time, s."""
        return self.sim.t_s

    def step(self) -> None:
        """One board frame: the board sends, the autopilot answers, the GCS reads and beats."""
        if self.heartbeats and self.t >= self._next_hb:
            self._next_hb = self.t + 1.0
            self.gcs.send(self.gcs.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS,
                                                        mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                        mavlink.MAV_STATE_ACTIVE))
        self.sim.step()
        if self.tlog is not None:
            mav = self._truth_mav
            self.tlog.write(fastcodec.pack(mav, self.sim.truth_message(mav)))
            mav.seq = (mav.seq + 1) % 256
            self.tlog.write(_PACK_SIM_POWER(mav, *self.sim.power_values()))
            mav.seq = (mav.seq + 1) % 256
        if self.autopilot_alive:
            self.ap.process_gcs()
            self.ap.process_board()
        # Without a log of it, the GCS only looks for STATUSTEXT: the rest is checked and
        # counted, not built (nothing of it flows back into the flight).
        for m in self.gcs.recv(only=None if self.gcs_log else _STATUSTEXT_ONLY):
            if m.get_type() == "STATUSTEXT":
                self.statustexts.append((self.t, m.text))
            if self.gcs_log:
                self.received.append(m)

    def run(self, seconds: float) -> None:
        """Let ``seconds`` of simulated time pass."""
        for _ in range(round(seconds * self.sim.config.loop_hz)):
            self.step()

    def close(self) -> None:
        """Flush and close the tlog, if there is one."""
        if self.tlog is not None:
            self.tlog.close()

    def send_command(self, command: int, *params: float) -> None:
        """Send a COMMAND_LONG from the GCS (the answer arrives with the next steps)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.gcs.send(self.gcs.mav.command_long_encode(1, 1, command, 0, *p))

    def arm_now(self, mode: int | None = None, ctl_type: int | None = None) -> None:
        """Arm (and set ``mode``, and CTL_TYPE: 0 PID, 1 LQ) directly, without the command
        round trip: for benchmarks."""
        if ctl_type is not None:
            self.ap.params.set("CTL_TYPE", ctl_type)
        if mode is not None:
            refused = self.ap.set_mode(mode)
            if refused:
                raise RuntimeError(refused)
        result, reason = self.ap.arm(True)
        if result != mavlink.MAV_RESULT_ACCEPTED:
            raise RuntimeError(reason)
