"""The effects the controllers' model leaves out, added to the SITL only:
separate noise seed, weaker reverse thrust, actuation delay, tether drag, pressure lag.

Open-loop stories drive a :class:`sitl.sim.Simulation` through a stub board (fixed codes,
the sensor frames recorded), so the plant does not depend on what the sensors say and two
runs can be compared frame by frame.
"""

import dataclasses
import math

import numpy as np
import pytest

from rovlink.protocol import MOTOR_STOP_CODE
from sitl.board import BoardOutputs
from sitl.plant import Plant
from sitl.sensors import SensorConfig
from sitl.sim import SimConfig, Simulation

ALL_RELAYS = 0b111


class StubBoard:
    """Holds fixed codes, relays on, and records the pressure counts of every frame."""

    def __init__(self) -> None:
        self.out = BoardOutputs(relays=ALL_RELAYS)
        self.ep = None
        self.pressure: list[list[int]] = []

    def receive(self) -> None:
        pass

    def send_frame(self, t_us, acc, gyro, mag, temp, pressure, leak, battery) -> None:
        self.pressure.append(list(pressure))


def sim(**config) -> Simulation:
    config.setdefault("sonar", False)
    config.setdefault("start_pos_ned", (0.0, 0.0, 2.0))
    return Simulation(None, SimConfig(**config), board=StubBoard())


def main_code(s: Simulation, code: int) -> None:
    s.board.out.codes = [code] + [MOTOR_STOP_CODE] * 4


# ---- defaults and validation -------------------------------------------------------------

DEFAULTS = dict(noise_seed=None, reverse_thrust_ratio=1.0, actuation_delay_frames=0,
                tether_drag_coeff=0.0, pressure_lag_frames=0)


def lockstep_trace(**config) -> list[tuple]:
    """Two seconds of a closed-loop depth step: truth and motor codes of every frame."""
    from autopilot.lockstep import Lockstep
    from rovlink.protocol import mavlink

    ls = Lockstep(gcs_log=False, seed=3, perturb=0.2, current_ned=(0.1, 0.05, 0.0), **config)
    ls.run(0.5)
    ls.arm_now(mavlink.ROV_MODE_ALT_HOLD, 1)
    ls.ap.refi.refs.depth = 1.5
    trace = []
    for _ in range(150):
        ls.step()
        t = ls.sim.truth()
        trace.append((*t.pos_ned, *t.q, *t.nu, *ls.sim.board.out.codes))
    return trace


def test_explicit_defaults_leave_a_lockstep_run_bit_identical():
    """The new fields at their defaults are today's SITL: same truth, same codes, to the bit
    (checked against the SITL before these fields existed when they were added)."""
    assert lockstep_trace() == lockstep_trace(**DEFAULTS)


@pytest.mark.parametrize("field, value, words", [
    ("reverse_thrust_ratio", 0.0, "(0, 1]"),
    ("reverse_thrust_ratio", 1.2, "(0, 1]"),
    ("reverse_thrust_ratio", math.nan, "(0, 1]"),
    ("actuation_delay_frames", -1, "0..50 board frames"),
    ("actuation_delay_frames", 51, "0..50 board frames"),
    ("actuation_delay_frames", 2.5, "0..50 board frames"),
    ("pressure_lag_frames", 51, "0..50 board frames"),
    ("tether_drag_coeff", -0.1, "≥ 0 N·s²/m³"),
    ("tether_drag_coeff", math.inf, "≥ 0 N·s²/m³"),
    ("noise_seed", -1, "≥ 0"),
    ("noise_seed", "7", "≥ 0"),
])
def test_an_effect_out_of_range_is_refused_naming_field_range_and_unit(field, value, words):
    with pytest.raises(ValueError, match=field) as e:
        SimConfig(**{field: value})
    assert words in str(e.value)


# ---- noise seed ------------------------------------------------------------------------------

def vehicle_numbers(s: Simulation) -> list[float]:
    v = s.vehicle
    return [v.m, *np.ravel(v.thruster_C)] + [float(x) for f in dataclasses.fields(v)
                                              for x in np.ravel(getattr(v, f.name))
                                              if isinstance(x, (float, np.floating))]


def noise_numbers(s: Simulation) -> list[float]:
    return [*s.sensors.acc_bias, *s.sensors.gyro_bias, *s.sensors.noise.next()]


def test_noise_seed_changes_the_noise_but_not_the_plant_and_seed_the_reverse():
    a = sim(seed=1, perturb=0.2, noise_seed=5)
    other_noise = sim(seed=1, perturb=0.2, noise_seed=6)
    other_plant = sim(seed=2, perturb=0.2, noise_seed=5)
    assert vehicle_numbers(a) == vehicle_numbers(other_noise)
    assert noise_numbers(a) != noise_numbers(other_noise)
    assert vehicle_numbers(a) != vehicle_numbers(other_plant)
    assert noise_numbers(sim(seed=1, perturb=0.2, noise_seed=5)) == noise_numbers(other_plant)
    # None: one seed drives both, as before the field existed.
    assert (noise_numbers(sim(seed=5, perturb=0.2))
            == noise_numbers(sim(seed=1, perturb=0.2, noise_seed=5)))


# ---- reverse thrust ----------------------------------------------------------------------

def push(code: int, ratio: float) -> tuple[float, float]:
    """Main thruster's thrust (N) and the surge speed (m/s) after 0.3 s from rest."""
    s = sim(reverse_thrust_ratio=ratio)
    main_code(s, code)
    for _ in range(30):
        s.step()
    return s.plant.thrust_N()[0], s.truth().nu[0]


def test_a_reverse_ratio_of_half_makes_a_reverse_push_half_as_strong_as_forward():
    f_fwd, u_fwd = push(MOTOR_STOP_CODE + 60, 0.5)
    f_rev, u_rev = push(MOTOR_STOP_CODE - 60, 0.5)
    f_sym, u_sym = push(MOTOR_STOP_CODE - 60, 1.0)
    # Without it, a reverse push is as strong as forward (to the driver's one-code asymmetry:
    # 127 is stop, 0 and 255 full reverse and forward).
    assert f_fwd > 10 and f_sym == pytest.approx(-f_fwd, rel=0.03)
    assert f_rev == pytest.approx(0.5 * f_sym, rel=1e-3)  # to the battery's lighter load
    assert f_rev == pytest.approx(-0.5 * f_fwd, rel=0.03)
    assert u_fwd > 0.02 and u_rev == pytest.approx(0.5 * u_sym, rel=0.05)  # slow: drag small
    assert push(MOTOR_STOP_CODE + 60, 1.0)[0] == f_fwd  # forward untouched


# ---- actuation delay ---------------------------------------------------------------------

def code_step_response(delay: int) -> list[float]:
    """Main thruster's thrust (N) each frame; the code steps up at frame 10."""
    s = sim(actuation_delay_frames=delay)
    out = []
    for k in range(60):
        if k == 10:
            main_code(s, MOTOR_STOP_CODE + 80)
        s.step()
        out.append(s.plant.thrust_N()[0])
    return out


def test_an_actuation_delay_of_5_frames_shifts_the_response_to_a_code_step_by_5_frames():
    now, late = code_step_response(0), code_step_response(5)
    first = [next(k for k, f in enumerate(r) if f != 0.0) for r in (now, late)]
    assert first == [10, 15]
    # The same response, 5 frames later (to the battery's slightly longer rest before it).
    np.testing.assert_allclose(late[15:], now[10:-5], rtol=1e-3)


# ---- tether drag -------------------------------------------------------------------------

def coast(depth_m: float, k: float, nu=(1.0, 0.0, 0.0, 0.0, 0.0, 0.0)) -> Plant:
    """Coast 2 s from ``nu`` at ``depth_m`` with the motors off, in open water."""
    s = sim(tether_drag_coeff=k, start_pos_ned=(0.0, 0.0, depth_m))
    plant = Plant(s.vehicle, None)
    plant.tether_drag_coeff = s.plant.tether_drag_coeff  # as the config set it
    plant.reset((0.0, 0.0, depth_m), nu=nu)
    plant.advance(2.0, [0.0] * 5)
    return plant


def test_tether_drag_slows_a_vehicle_coasting_at_depth_more_than_at_the_surface():
    u = {(d, k): coast(d, k).x[7] for d in (0.5, 8.0) for k in (0.0, 5.0)}
    assert u[8.0, 0.0] == pytest.approx(u[0.5, 0.0], abs=1e-3)  # hull drag alone: no depth
    slowed_near_surface = u[0.5, 0.0] - u[0.5, 5.0]
    slowed_at_depth = u[8.0, 0.0] - u[8.0, 5.0]
    assert 0.0 < slowed_near_surface and slowed_at_depth > 3 * slowed_near_surface


def test_tether_drag_opposes_the_velocity_through_the_water_with_k_d_v_squared():
    plant = Plant(sim().vehicle, None, current_ned=(0.0, 0.5, 0.0))
    plant.tether_drag_coeff = 2.0
    plant.reset((0.0, 0.0, 3.0), euler=(0.0, 0.0, math.pi / 2), nu=(1.0, 0.0, 0.0, 0, 0, 0))
    fn, fe, fd = plant.tether_force_ned()  # heading east at 1 m/s into 0.5 m/s of current
    assert (fn, fd) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert fe == pytest.approx(-2.0 * 3.0 * 0.5 * 0.5)
    # At the stern: a sideways drag yaws the vehicle (N = x_t · f_y), a surge drag does not.
    def change_by_tether(nu):
        """What the tether changes in one step of ν (u, v, w, p, q, r) from ``nu``."""
        ends = []
        for k_d in (2.0, 0.0):
            p = Plant(sim().vehicle, None)
            p.tether_drag_coeff = k_d
            p.reset((0.0, 0.0, 3.0), nu=nu)
            p.step([0.0] * 5)
            ends.append(np.array(p.x[7:13]))
        return ends[0] - ends[1]

    sideways = change_by_tether((0.0, 0.5, 0.0, 0, 0, 0))
    assert sideways[1] < 0 and sideways[5] > 0  # the stern held back: the bow swings on
    surging = change_by_tether((0.5, 0.0, 0.0, 0, 0, 0))
    assert surging[0] < 0 and surging[5] == pytest.approx(0.0, abs=1e-12)


# ---- pressure lag ------------------------------------------------------------------------

def pressure_counts(lag: int) -> list[list[int]]:
    """Raw pressure counts each frame; the vehicle is moved 1.5 m deeper at frame 20."""
    s = sim(pressure_lag_frames=lag, sensors=SensorConfig(pressure_noise_v=0.0))
    for k in range(60):
        if k == 20:
            s.plant.reset((0.0, 0.0, 3.5))
        s.step()
    return s.board.pressure


def test_a_pressure_lag_of_10_frames_delays_the_raw_counts_by_10_frames():
    now, late = pressure_counts(0), pressure_counts(10)
    assert now[21][0] > now[19][0] + 20  # 1.5 m deeper is ~ 30 counts
    assert late[10:] == now[:-10]
    assert late[:10] == [now[0]] * 10  # the oldest state there is, until 10 frames passed
    assert late[29] == late[19] and late[30] == now[20]


# ---- rov sitl ----------------------------------------------------------------------------

@pytest.mark.parametrize("args, says", [
    (["--reverse-thrust-ratio", "0"], "--reverse-thrust-ratio must be in (0, 1]"),
    (["--actuation-delay-frames", "60"], "--actuation-delay-frames must be an integer 0..50"),
    (["--tether-drag", "-2"], "--tether-drag must be finite and ≥ 0 N·s²/m³"),
    (["--pressure-lag-frames", "-1"], "--pressure-lag-frames must be an integer 0..50"),
    (["--noise-seed", "-3"], "--noise-seed must be None or an integer ≥ 0"),
])
def test_rov_sitl_refuses_an_effect_out_of_range_in_one_line(capsys, args, says):
    from autopilot.cli import main

    assert main(["sitl", *args, "--duration", "0.1", "--truth", "none"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rov sitl: ") and says in err, err


def test_rov_sitl_help_documents_the_effects(capsys):
    from autopilot.cli import main

    with pytest.raises(SystemExit):
        main(["sitl", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    for option in ("--noise-seed N", "--reverse-thrust-ratio R", "--actuation-delay-frames N",
                   "--tether-drag K", "--pressure-lag-frames N", "N·s²/m³"):
        assert option in out
