"""One simulated vehicle: plant, power, sensors, SONAR, faults and the board, loop by loop.

:meth:`Simulation.step` is one board loop (10 ms at the default 100 Hz):

1. the board applies the commands that arrived and runs its watchdog;
2. the plant integrates one loop with the resulting motor voltages;
3. the batteries sag with the motor currents;
4. the sensors sample the new state and the board sends the frame
   (``ROV_BOARD_ANALOG`` then ``RAW_IMU``), plus SONAR and status when due.

Nothing here reads a clock: the simulated time advances by one loop per step,
so a seed gives a bit-identical run (lockstep determinism).  The runners in
:mod:`sitl.runner` decide when to call :meth:`step`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle
from rovcore.world import World
from rovlink.endpoint import Endpoint
from rovlink.fastcodec import frame_packer
from rovlink.protocol import board_status, mavlink
from sitl.board import LOOP_HZ, BoardEmulator
from sitl.faults import CLEAR_ALL, FAULTS, FaultError, Faults, by_wire_name
from sitl.plant import DT_DEFAULT, Plant, Truth
from sitl.power import Battery
from sitl.sensors import SensorConfig, Sensors
from sitl.sonar import HEADS, Sonar, SonarConfig

#: Longest ``actuation_delay_frames`` and ``pressure_lag_frames``, board frames (0.5 s at 100 Hz).
MAX_DELAY_FRAMES = 50
#: ``(mav, *Simulation.power_values()) -> frame``: ROV_SIM_POWER packed without a message object
#: (it goes out with every truth message, and every frame into a lockstep tlog).
PACK_SIM_POWER = frame_packer(mavlink.MAVLink_rov_sim_power_message)


@dataclass
class SimConfig:
    """How to set up a simulation (every field has a usable default).

    The last five fields are effects the controllers' model leaves out, added to the SITL
    only; their defaults leave a run bit-identical to one without them.

    Attributes
    ----------
    seed : int
        Seed of the plant's perturbation (``perturb``), and of the sensor noise and biases
        unless ``noise_seed`` is given.
    noise_seed : int or None
        Seed of the sensor (and SONAR) noise and biases, ≥ 0; None: ``seed``.
    reverse_thrust_ratio : float
        Thrusters weaker in reverse: a negative thrust is multiplied by this, in (0, 1]
        (dimensionless; 1 = symmetric, as the controllers' model has it).
    actuation_delay_frames : int
        Extra delay between the motor codes the board holds and the ones the motors see,
        0..50 board frames (1/``loop_hz`` s each).
    tether_drag_coeff : float
        k of the tether drag F = −k · d · |v_r| v_r, N·s²/m³ (N per metre of depth per
        (m/s)²), ≥ 0; see :class:`sitl.plant.Plant`.  About 5 is an 8 mm tether hanging
        the whole depth, swept broadside (½ ρ C_d d_t with C_d ≈ 1.2).
    pressure_lag_frames : int
        The pressure sensors report the vehicle's state (depth, attitude, speed) of this
        many board frames ago, 0..50 frames.
    """

    seed: int = 0  #: perturbation, and noise and biases unless noise_seed is given
    perturb: float = 0.0  #: each model coefficient off by up to ±perturb (0.2 = ±20 %)
    current_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: water velocity, m/s
    world: str | Path | None = None  #: world file; None = the packaged pool
    loop_hz: int = LOOP_HZ  #: board loop and sensor rate, Hz
    plant_dt: float = DT_DEFAULT  #: integration step, s
    start_pos_ned: tuple[float, float, float] = (0.0, 0.0, 0.3)  #: m
    start_euler: tuple[float, float, float] = (0.0, 0.0, 0.0)  #: roll, pitch, yaw, rad
    sonar: bool = True
    sonar_head: str = "fixed"  #: "fixed" beams or a "scanning" head (sitl/sonar.py)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    sonar_config: SonarConfig = field(default_factory=SonarConfig.load)
    noise_seed: int | None = None  #: sensor noise and biases; None = seed
    reverse_thrust_ratio: float = 1.0  #: negative thrust × this, (0, 1]
    actuation_delay_frames: int = 0  #: codes → motors, board frames
    tether_drag_coeff: float = 0.0  #: N·s²/m³: F = −k·depth·|v_r|·v_r
    pressure_lag_frames: int = 0  #: pressure sensors' latency, board frames

    def __post_init__(self) -> None:
        ns = self.noise_seed
        if ns is not None and (not _is_int(ns) or ns < 0):
            raise ValueError(f"noise_seed must be None or an integer ≥ 0, got {ns!r}")
        r = self.reverse_thrust_ratio
        if not (_is_real(r) and 0.0 < r <= 1.0):
            raise ValueError(f"reverse_thrust_ratio must be in (0, 1] (dimensionless), got {r!r}")
        for name in ("actuation_delay_frames", "pressure_lag_frames"):
            n = getattr(self, name)
            if not _is_int(n) or not 0 <= n <= MAX_DELAY_FRAMES:
                raise ValueError(f"{name} must be an integer 0..{MAX_DELAY_FRAMES} board frames, "
                                 f"got {n!r}")
        if self.sonar_head not in HEADS:
            raise ValueError(f"sonar_head must be one of {', '.join(HEADS)}, "
                             f"got {self.sonar_head!r}")
        k = self.tether_drag_coeff
        if not (_is_real(k) and math.isfinite(k) and k >= 0.0):
            raise ValueError(f"tether_drag_coeff must be finite and ≥ 0 N·s²/m³, got {k!r}")


def _is_int(x) -> bool:
    return isinstance(x, (int, np.integer)) and not isinstance(x, bool)


def _is_real(x) -> bool:
    # NaN fails every comparison, so the range checks refuse it too.
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


class Simulation:
    """A simulated vehicle behind a board link.

    Parameters
    ----------
    board_endpoint : Endpoint
        The board's side of the link to the autopilot.
    config : SimConfig
    params : ParamRegistry, optional
        Sensor scales and geometry (default: the registry's defaults).
    vehicle : Vehicle, optional
        The truth model before perturbation (default: ``rovcore/vehicle.toml``).
    board : optional
        A board implementation to use instead of ``BoardEmulator(board_endpoint)``, with the
        same duties (``receive``, ``send_frame``, ``out``, ``ep``, ``wait_for_command``), for
        example :class:`sitl.firmware_board.FirmwareBoard`; ``board_endpoint`` is then unused.
    """

    def __init__(self, board_endpoint: Endpoint | None, config: SimConfig | None = None,
                 params: ParamRegistry | None = None, vehicle: Vehicle | None = None,
                 board: BoardEmulator | None = None) -> None:
        self.config = c = config or SimConfig()
        # Two seeds, so a campaign can cross noise with plants: None keeps today's single seed.
        noise_seed = c.seed if c.noise_seed is None else c.noise_seed
        rng = np.random.default_rng(noise_seed)
        base = vehicle or Vehicle.load()
        self.vehicle = base.perturbed(c.perturb, c.seed) if c.perturb > 0 else base
        self.world = World.load(c.world)
        self.plant = Plant(self.vehicle, self.world, c.current_ned, c.plant_dt)
        self.plant.reverse_thrust_ratio = float(c.reverse_thrust_ratio)
        self.plant.tether_drag_coeff = float(c.tether_drag_coeff)
        self.plant.reset(c.start_pos_ned, c.start_euler)
        self.params = params or ParamRegistry()
        self.sensors = Sensors(self.params, c.sensors, rng)
        self.sonar = (Sonar(self.world, c.sonar_config, rng, c.sonar_head, noise_seed,
                            c.loop_hz) if c.sonar else None)
        self.battery = Battery()
        self.faults = Faults()
        if board is None:
            if board_endpoint is None:
                raise ValueError("Simulation needs a board_endpoint or a board")
            board = BoardEmulator(board_endpoint, c.loop_hz)
        self.board = board
        self.loop_dt = 1.0 / c.loop_hz
        self.steps = 0
        self.motor_amps = [0.0] * self.vehicle.n_thrusters
        #: the bus voltage the motors drew :attr:`motor_amps` at over the last step, V (the
        #: packs sag only after it), so that their power is motor_amps × motor_bus_volts
        self.motor_bus_volts = self.battery.bus_volts
        #: the ground truth at the end of the last :meth:`step`, what its sensors sampled (the
        #: same as :meth:`truth` until something moves the plant; None before the first step)
        self.last_truth: Truth | None = None
        # What the buoyancy and current faults changed in the plant, so clearing them puts
        # back what was there before (a test's own offset, the --current of the command line).
        self._fault_dB_N = 0.0
        self._fault_current: tuple[float, float, float] | None = None
        self._current_before = self.plant.current_ned
        # The unmodelled latencies: FIFOs of what the motors and the pressure ports get, oldest
        # first; None when off, so the default path does no extra work.  The motors start with
        # the board's initial (stop) codes; the ports report the oldest state they have until
        # n frames have passed.
        n = c.actuation_delay_frames
        self._codes_fifo = (deque([list(self.board.out.codes)] * n) if n else None)
        n = c.pressure_lag_frames
        self._pressure_fifo = deque(maxlen=n + 1) if n else None

    @property
    def t_s(self) -> float:
        """Simulated time, s."""
        return self.steps * self.loop_dt

    def step(self) -> None:
        """Run one board loop (see the module docstring)."""
        faults, board, plant = self.faults, self.board, self.plant
        active = faults.active  # Faults.get is a look-up in it
        board.rx_enabled = "link_rx_drop" not in active
        board.tx_enabled = "link_tx_drop" not in active
        board.receive()
        if (faults.active or self._fault_dB_N or self._fault_current is not None
                or plant.push_body_mps2 is not None):
            self._apply_plant_faults()

        powered = board.out.motor_powered()
        dead = active.get("motor_dead") if active else None
        if dead is not None and 0 <= dead.index < len(powered):
            powered[dead.index] = False
        codes = board.out.codes
        if self._codes_fifo is not None:  # the motors see the codes of n frames ago
            self._codes_fifo.append(list(codes))
            codes = self._codes_fifo.popleft()
        bus_volts = self.battery.bus_volts  # the packs change only in update(), below
        volts = plant.volts_from_codes(codes, powered, bus_volts)
        if active and ("thruster_weak" in active or "thruster_reversed" in active):
            self._thruster_faults(volts)
        plant.advance(self.loop_dt, volts)
        self.steps += 1

        thrust = plant.thrust_N()
        self.motor_amps = self.battery.motor_amps(thrust, bus_volts)
        self.motor_bus_volts = bus_volts
        total = sum(self.motor_amps) + self.battery.config.hotel_amps
        packs = self.battery.update(total, self.loop_dt, faults)

        truth = self.last_truth = plant.truth()
        acc, gyro, mag, temp = self.sensors.imu(truth.f_body, truth.nu[3:], truth.R_nb,
                                                self.motor_amps, self.loop_dt, faults)
        u_rel = truth.nu[0] - self._current_body(truth)[0]
        depth, R_nb = truth.pos_ned[2], truth.R_nb
        if self._pressure_fifo is not None:  # the ports report the state of n frames ago
            self._pressure_fifo.append((depth, R_nb, u_rel))
            depth, R_nb, u_rel = self._pressure_fifo[0]
        pressure, leak, battery = self.sensors.analog(depth, R_nb, u_rel, packs, faults)
        t_us = int(round(self.t_s * 1e6))
        board.send_frame(t_us, acc, gyro, mag, temp, pressure, leak, battery)
        if self.sonar is not None:
            readings = self.sonar.update(self.steps, truth.pos_ned, truth.R_nb)
            if readings and board.tx_enabled:
                for m in self.sonar.messages(board.ep.mav, t_us // 1000, readings):
                    board.ep.send(m)
        faults.tick(self.t_s)  # so a fault injected now starts with the next loop

    def _thruster_faults(self, volts: list[float]) -> None:
        """``thruster_weak`` and ``thruster_reversed`` on the motors' voltages (thrust ∝ u|u|,
        so √fraction of the voltage gives the fraction of the thrust)."""
        weak = self.faults.get("thruster_weak")
        if weak is not None and 0 <= weak.index < len(volts):
            volts[weak.index] *= math.sqrt(weak.value)
        reversed_ = self.faults.get("thruster_reversed")
        if reversed_ is not None and 0 <= reversed_.index < len(volts):
            volts[reversed_.index] = -volts[reversed_.index]

    def _apply_plant_faults(self) -> None:
        """Put the ``buoyancy``, ``current`` and ``shock`` faults into the plant, or take them
        out, and carry out a ``kidnap``."""
        plant, faults = self.plant, self.faults
        shock = faults.get("shock")
        if shock is None:
            plant.push_body_mps2 = None
        else:  # along DIRECTION in the body's x-y plane
            psi = math.radians(shock.direction)
            plant.push_body_mps2 = (shock.value * math.cos(psi), shock.value * math.sin(psi))
        kidnap = faults.active.pop("kidnap", None)  # once: then it is over
        if kidnap is not None:
            beta = math.radians(kidnap.direction)
            plant.move_by(kidnap.value * math.cos(beta), kidnap.value * math.sin(beta))
        b = faults.get("buoyancy")
        dB = b.value if b is not None else 0.0  # ΔB, N, added to B in g(η)
        if dB != self._fault_dB_N:
            plant.buoyancy_offset_N += dB - self._fault_dB_N
            self._fault_dB_N = dB
        c = faults.get("current")
        if c is None:
            v_c = None
        else:  # Fossen's v_c = V_c (cos β_c, sin β_c, 0), NED
            beta = math.radians(c.direction)
            v_c = (c.value * math.cos(beta), c.value * math.sin(beta), 0.0)
        if v_c != self._fault_current:
            if self._fault_current is None:
                self._current_before = plant.current_ned
            plant.current_ned = self._current_before if v_c is None else v_c
            self._fault_current = v_c

    def _current_body(self, truth: Truth) -> tuple[float, float, float]:
        cn, ce, cd = self.plant.current_ned
        R = truth.R_nb
        return (R[0] * cn + R[3] * ce + R[6] * cd, R[1] * cn + R[4] * ce + R[7] * cd,
                R[2] * cn + R[5] * ce + R[8] * cd)

    # ---- truth and control channel -----------------------------------------------------

    def truth(self) -> Truth:
        """Ground truth now."""
        return self.plant.truth()

    def truth_message(self, mav):
        """ROV_STATE with source TRUTH, the same schema as the estimator's."""
        t = self.plant.truth()
        return mav.rov_state_encode(int(round(self.t_s * 1e6)), mavlink.ROV_STATE_TRUTH,
                                    list(t.q), list(t.nu[3:]), list(t.pos_ned), list(t.vel_ned),
                                    list(t.nu[:3]))

    def power_values(self) -> tuple[int, list[float], float]:
        """The fields of ROV_SIM_POWER now, for :data:`PACK_SIM_POWER`: board time (µs), the
        five motor currents over the last step (A) and the bus voltage they were drawn at (V)."""
        return int(round(self.t_s * 1e6)), self.motor_amps, self.motor_bus_volts

    def board_status_message(self, mav):
        """ROV_BOARD_STATUS of the board's outputs now (codes, relays, lamps), for the truth
        channel: what a camera process needs to light its scene, with either board."""
        b, out = self.board, self.board.out
        return board_status(
            mav, int(round(self.t_s * 1e6)), self.steps & 0xFFFFFFFF,
            getattr(b, "cmd_received", 0) & 0xFFFFFFFF, getattr(b, "cmd_dropped", 0) & 0xFFFFFFFF,
            getattr(b, "last_seq", 0) & 0xFFFF, self.config.loop_hz, list(out.codes)[:5],
            out.relays, out.lamps, int(bool(getattr(b, "tripped", False))))

    def handle_control(self, msg) -> tuple[bool, str] | None:
        """Act on a ROV_SIM_FAULT.

        Returns
        -------
        (bool, str) or None
            None for any other message; else whether it was done and the acknowledgement
            (≤ 50 characters, for a STATUSTEXT): ``"injected leak"``, ``"cleared all faults"``,
            or why it was refused (``"unknown fault 'gremlins'"``); nothing is injected then.
        """
        if msg.get_type() != "ROV_SIM_FAULT":
            return None
        name = msg.fault.decode() if isinstance(msg.fault, bytes) else msg.fault
        name = name.split("\x00", 1)[0]
        name = by_wire_name(name) or name  # thruster_reversed arrives as thruster_reverse
        direction = float(getattr(msg, "direction", 0.0))  # an extension: 0 from old senders
        if math.isnan(msg.duration):  # garbage, not an order to clear
            return False, f"{name}: duration must be a number, s"[:50]
        if msg.duration < 0:
            if name == CLEAR_ALL:
                self.faults.clear()
                return True, "cleared all faults"
            if name not in FAULTS:
                return False, f"unknown fault {name!r}"[:50]
            self.faults.clear(name)
            return True, f"cleared {name}"
        if name not in FAULTS:
            return False, f"unknown fault {name!r}"[:50]
        try:
            self.faults.inject(name, msg.duration or None, msg.index, msg.value, direction)
        except FaultError as e:
            return False, str(e)[:50]
        fault = self.faults.active.get(name)
        if fault is None:  # leak 0
            return True, f"cleared {name}"
        return True, ack_text(name, fault.index, fault.value, fault.direction,
                              fault.until_s - self.faults.now_s)


def ack_text(name: str, index: int, value: float, direction: float, duration_s: float) -> str:
    """What the SITL says when fault ``name`` was injected, ≤ 50 characters:
    ``"injected battery_drop 2: 6 V for 5 s"``."""
    spec = FAULTS[name]
    text = f"injected {name}"
    if spec.indices:
        text += f" {index}"
    if "value" in spec.args and name != "leak":
        text += f": {value:g} {spec.unit.split(',')[0]}"
    if "direction" in spec.args:
        text += f" to {direction:g} deg"
    if 0 < duration_s < math.inf:  # 0 and inf: until cleared
        text += f" for {duration_s:g} s"
    return text[:50]
