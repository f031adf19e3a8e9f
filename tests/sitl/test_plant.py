"""Open-loop physics of the simulated vehicle."""

import dataclasses
import math

import numpy as np
import pytest

from rovcore import model
from rovcore.vehicle import Vehicle
from rovcore.world import World
from sitl.plant import Plant

VEH = Vehicle.load()


def energy(plant: Plant) -> float:
    """Kinetic (with added mass) plus potential energy of the restoring forces, J."""
    x = plant.x
    nu = np.array(x[7:13])
    M = model.M(plant.vehicle)
    kinetic = 0.5 * nu @ M @ nu
    R = np.array(plant.truth().R_nb).reshape(3, 3)
    # Potential of the buoyancy couple: B |z_b| (1 - cos of the tilt of the body z axis).
    tilt_cos = R[2, 2]
    return kinetic + plant.vehicle.B * abs(plant.vehicle.r_b[2]) * (1 - tilt_cos)


def test_terminal_surge_speed_matches_thrust_damping_balance():
    plant = Plant(VEH)
    plant.reset((0, 0, 2.0))
    volts = [12.0, 0, 0, 0, 0]
    thrust = VEH.thruster_C[0] * 12.0**2
    # thrust = -X_u u - X_uu u^2  ->  solve the quadratic
    a, b = -VEH.quadratic_damping[0], -VEH.linear_damping[0]
    u_analytic = (-b + math.sqrt(b * b + 4 * a * thrust)) / (2 * a)
    plant.buoyancy_offset_N = VEH.W - VEH.B  # neutral, so depth stays put
    for _ in range(60 * 200):
        plant.step(volts)
    u = plant.x[7]
    assert u == pytest.approx(u_analytic, rel=0.02), (u, u_analytic)


def test_motors_off_the_vehicle_rises_to_the_surface():
    plant = Plant(VEH)
    plant.reset((0, 0, 3.0))
    for _ in range(200 * 120):
        plant.step([0.0] * 5)
    # It floats with the top of its hull just out of the water (0.4 % positive buoyancy).
    assert plant.depth == pytest.approx(model.floating_depth(VEH), abs=1e-3), plant.depth
    assert abs(plant.x[9]) < 1e-3  # at rest there


def test_full_upward_thrust_cannot_lift_it_out_of_the_water():
    plant = Plant(VEH)
    plant.reset((0, 0, 1.0))
    aft = -24.0 * math.sqrt(0.55 / 0.58)  # no pitching moment: aft arm 0.58 m, fore 0.55 m
    for _ in range(200 * 20):
        plant.step([0, 0, 0, -24.0, aft])
    # About 95 N up against W = 457 N: it breaches further, but its hull stays in the water.
    assert -VEH.diameter / 2 < plant.depth < 0.06, plant.depth


def test_roll_disturbance_decays():
    plant = Plant(VEH)
    plant.reset((0, 0, 2.0), euler=(math.radians(20), 0, 0))
    peaks = []
    for k in range(200 * 30):
        plant.step([0.0] * 5)
        if k % 200 == 0:
            peaks.append(abs(math.degrees(math.atan2(plant.truth().R_nb[7],
                                                     plant.truth().R_nb[8]))))
    assert max(peaks[-5:]) < 0.5 < peaks[0] / 10


def test_energy_is_conserved_without_damping():
    free = dataclasses.replace(VEH, linear_damping=np.zeros(6), quadratic_damping=np.zeros(6))
    free = dataclasses.replace(free, m=free.volume * free.rho)  # neutral: no work by W - B
    plant = Plant(free)
    plant.reset((0, 0, 2.0), euler=(math.radians(15), math.radians(5), 0),
                nu=(0.3, 0.1, -0.05, 0.2, 0.05, 0.1))
    e0 = energy(plant)
    for _ in range(200 * 60):
        plant.step([0.0] * 5)
    assert energy(plant) == pytest.approx(e0, rel=1e-3)


def rk4_step(plant: Plant, volts) -> None:
    """One step by RK4: a jump of the state (here of nothing) restarts the multistep."""
    plant.move_by(0.0, 0.0)
    plant.step(volts)


def test_adams_bashforth_is_as_accurate_as_rk4():
    """AB4 and RK4 at 200 Hz against RK4 at 2 kHz, through a manoeuvre."""
    ab, rk, fine = Plant(VEH), Plant(VEH), Plant(VEH, dt=1 / 2000)
    for p in (ab, rk, fine):
        p.reset((0, 0, 2.0), euler=(0.2, 0.1, 0.5), nu=(0.5, 0.1, 0.0, 0.3, 0.0, 0.2))
    for k in range(200 * 5):
        volts = [16.0 * math.sin(k / 150), 8.0, -6.0, 10.0 * math.cos(k / 90), 9.0]
        ab.step(volts)
        rk4_step(rk, volts)
        for _ in range(10):
            rk4_step(fine, volts)
    err_ab = np.max(np.abs(np.array(ab.x) - fine.x))
    err_rk = np.max(np.abs(np.array(rk.x) - fine.x))
    # Both errors are dominated by holding the motor lag over a step, the same in both.
    assert err_ab < 1e-4 and err_ab < 3 * err_rk + 1e-9, (err_ab, err_rk)


def test_current_drifts_a_passive_vehicle_with_the_water():
    plant = Plant(VEH, current_ned=(0.0, 0.2, 0.0))  # across the hull: sway damping is strong
    plant.reset((0, 0, 2.0))
    plant.buoyancy_offset_N = VEH.W - VEH.B
    for _ in range(200 * 60):
        plant.step([0.0] * 5)
    assert plant.truth().vel_ned[1] == pytest.approx(0.2, abs=0.005)


def test_thruster_lag_dead_band_saturation_and_relays():
    plant = Plant(VEH)
    volts = plant.volts_from_codes([255, 0, 129, 127, 200], [True, True, True, True, False], 24.0)
    assert volts[:4] == [24.0, -24.0, 0.0, 0.0] and volts[4] == 0.0  # dead band; relay off
    assert plant.volts_from_codes([300, -5, 127, 127, 127], [True] * 5, 24.0)[:2] == [24.0, -24.0]
    plant.step([24.0, 0, 0, 0, 0])
    lagged = plant.motor_volts[0]
    assert 0 < lagged < 24.0 * (1 - math.exp(-plant.dt / VEH.time_constant)) + 1e-9
    for _ in range(200):  # ten time constants
        plant.step([24.0, 0, 0, 0, 0])
    assert plant.thrust_N()[0] == pytest.approx(VEH.thruster_C[0] * 24**2, rel=1e-3)


def test_the_vehicle_collides_with_the_floor_and_walls():
    world = World()  # the default pool: floor at 4 m, walls at n = +-12.5
    plant = Plant(VEH, world)
    plant.reset((0.0, 5.0, 3.0))
    aft = 24.0 * math.sqrt(0.60 / 0.63)  # sway and heave without turning or pitching
    down = 24.0 * math.sqrt(0.55 / 0.58)
    for _ in range(100 * 20):
        plant.advance(0.01, [0.0, 24.0, aft, 24.0, down])  # to starboard and down, full
    _, e, d = plant.truth().pos_ned
    r = VEH.diameter / 2
    assert 6.25 - r - 0.02 < e <= 6.25 - r + 1e-6, e  # against the east wall
    assert 4.0 - r - 0.02 < d <= 4.0 - r + 1e-6, d  # and on the floor
    assert plant.collisions > 0
