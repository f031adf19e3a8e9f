"""The simulated vehicle's motion: Fossen's model from rovlink, integrated with RK4.

State x = (n, e, d, q_w, q_x, q_y, q_z, u, v, w, p, q, r): NED position (m), the
body-to-NED quaternion, and ν in the body frame (m/s, rad/s).

    ṗ = R_nb(q) ν₁           q̇ = ½ q ⊗ (0, ν₂)         ν̇ = M⁻¹(τ − C(ν)ν − D(ν_r)ν_r − g)

    τ = B_u (u|u|) + τ_t,     τ_t = [f_t; r_t × f_t],     f_t = R_nbᵀ (−k d |v_r| v_r)

- **Integrator:** fixed step ``dt`` (default 1/200 s, two steps per 100 Hz board
  frame), fourth order: Adams–Bashforth 4, started and restarted with classic RK4.
  Why not RK4 throughout: RK4 costs four model evaluations a step, AB4 one, and at
  about 7 µs an evaluation in CPython RK4 alone would cap the simulator near 130×
  real time, below the 200× goal.  AB4 has the same order; its stability limit
  (|λ·dt| < 0.3 on the imaginary axis) is ten times the fastest mode here (the
  passive roll oscillation, ω ≈ 6.4 rad/s, so |λ·dt| ≈ 0.03).  The history is
  discarded, and RK4 restarts it, whenever the state or the model jumps (reset,
  a collision, a buoyancy or current change).  A test holds AB4 against RK4.
- **Thrusters:** each motor's voltage follows its command with a first-order lag
  (exact discretization, once per step), thrust F = C·u|u| along its axis, and the
  force is held over the step.  A motor gives thrust only while its relay is on.
  ``reverse_thrust_ratio`` (SITL only) scales a negative thrust, and the
  main thruster's reaction torque with it: weaker propellers in reverse, which the
  controllers' model leaves out.  :meth:`thrust_N` includes it, so the motor currents
  (computed from the thrust) fall with it too.
- **Tether drag** (SITL only, ``tether_drag_coeff`` = k, N·s²/m³, default 0 = off):
  the tether paid out grows with the depth d = max(z, 0) of the CG and is swept
  through the water, so it pulls against the vehicle's velocity relative to the
  water v_r = ṗ − v_c (NED, at the CG) with magnitude k·d·|v_r|².  The force acts
  at the tether point r_t = (−L/2, 0, 0), the stern, so it also yaws and pitches
  the vehicle; it is evaluated at the start of each step and held, like the thrust.
- **Current:** a constant NED water velocity enters through ν_r = ν − ν_c.
- **Surface:** buoyancy falls with the submerged fraction of the hull's cross
  section near the surface (:func:`rovcore.model.submerged_fraction`, a smooth
  cubic over one hull diameter), so the vehicle cannot fly out of the water; it
  floats at :func:`rovcore.model.floating_depth`.
- **Push:** ``push_body_mps2`` (the ``shock`` fault) adds its Δv = a·T to ν₁ at the start
  of each frame it lasts, so the frame's mean acceleration, and the accelerometer, carry it.
- **World:** after each frame the hull (spheres along its axis) is pushed out of
  the floor, walls and obstacles, and its velocity into them removed.

Everything runs on Python floats: at this size, numpy's per-call overhead costs
more than the arithmetic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rovcore.dynamics import Dynamics
from rovcore.kinematics import R_nb_flat
from rovcore.model import code_to_volts, submerged_fraction, thruster_matrix
from rovcore.vehicle import Vehicle
from rovcore.world import World

DT_DEFAULT = 1.0 / 200.0


@dataclass
class Truth:
    """Ground truth at one instant, in the same terms as the estimate (ROV_STATE)."""

    t_s: float
    pos_ned: tuple[float, float, float]  # m
    q: tuple[float, float, float, float]  # body → NED, (w, x, y, z)
    nu: tuple[float, ...]  # (u, v, w, p, q, r), m/s and rad/s
    vel_ned: tuple[float, float, float]  # m/s
    f_body: tuple[float, float, float]  # specific force at the CG, body axes, m/s²
    R_nb: tuple[float, ...]  # row major


class Plant:
    """Integrates the vehicle's motion.

    Parameters
    ----------
    vehicle : Vehicle
        The truth model (possibly :meth:`Vehicle.perturbed`).
    world : World, optional
        Pool and obstacles for collisions; None for open water.
    current_ned : sequence of 3 float
        Water velocity in NED, m/s.
    dt : float
        Integration step, s.
    """

    def __init__(self, vehicle: Vehicle, world: World | None = None,
                 current_ned=(0.0, 0.0, 0.0), dt: float = DT_DEFAULT) -> None:
        self.vehicle = vehicle
        self.dyn = Dynamics(vehicle)
        self._nu_dot = self.dyn.nu_dot_floats
        self.world = world
        self._current_ned = tuple(float(c) for c in current_ned)
        self._buoyancy_offset_N = 0.0
        self._history: list[tuple] = []  # f at the last three steps, newest first
        self.dt = dt
        self.t = 0.0
        self.x = [0.0, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.motor_volts = [0.0] * vehicle.n_thrusters
        # tau = B_u (u|u|), kept sparse: each thruster acts on one or two DOF.
        self._B_sparse = [[(j, b) for j, b in enumerate(row) if b != 0.0]
                          for row in thruster_matrix(vehicle).tolist()]
        self._C = tuple(vehicle.thruster_C.tolist())
        self.reverse_thrust_ratio = 1.0  #: a negative thrust × this (every C here is > 0)
        self.tether_drag_coeff = 0.0  #: k, N·s²/m³ (see the module docstring)
        self.tether_x = -vehicle.length / 2  #: the tether point, m along body x (the stern)
        self._lag = 1.0 - math.exp(-dt / vehicle.time_constant)
        self._radius = vehicle.diameter / 2
        self._B0 = vehicle.B
        # Voltage per volt of bus for every driver code (dead band, range): a table lookup per
        # motor is far cheaper than numpy on five values, and the codes change every frame.
        veh = self.vehicle
        self._volts_per_bus = code_to_volts(veh, np.arange(veh.code_min, veh.code_max + 1),
                                            v_bus=1.0).tolist()
        self.f_body = (0.0, 0.0, -vehicle.g)
        self.collisions = 0
        self._safe_at, self._safe_r2 = (0.0, 0.0, 0.0), 0.0  # see _collide
        #: an outside push through the CG, body (x, y), m/s² (the ``shock`` fault); None = none
        self.push_body_mps2: tuple[float, float] | None = None

    # ---- state -------------------------------------------------------------------------

    def reset(self, pos_ned=(0.0, 0.0, 0.5), euler=(0.0, 0.0, 0.0), nu=(0.0,) * 6) -> None:
        """Place the vehicle: NED position (m), Euler angles (rad), body velocity."""
        from rovcore.kinematics import quat_from_euler

        q = quat_from_euler(*euler).tolist()
        self.x = [*map(float, pos_ned), *q, *map(float, nu)]
        self.motor_volts = [0.0] * self.vehicle.n_thrusters
        self._history.clear()
        self._safe_r2 = 0.0

    def move_by(self, north_m: float, east_m: float) -> None:
        """Carry the vehicle ``north_m``, ``east_m`` (m) without turning or slowing it: lifted
        and set down by hand (the ``kidnap`` fault)."""
        self.x[0] += north_m
        self.x[1] += east_m
        self._history.clear()  # the state jumped
        self._safe_r2 = 0.0  # and the clearance to the walls must be looked at again

    @property
    def current_ned(self) -> tuple[float, float, float]:
        """Water velocity in NED, m/s."""
        return self._current_ned

    @current_ned.setter
    def current_ned(self, value) -> None:
        self._current_ned = tuple(float(c) for c in value)
        self._history.clear()

    @property
    def buoyancy_offset_N(self) -> float:
        """Extra buoyancy, N (the ±10 N disturbance of a depth-hold test)."""
        return self._buoyancy_offset_N

    @buoyancy_offset_N.setter
    def buoyancy_offset_N(self, value: float) -> None:
        self._buoyancy_offset_N = float(value)
        self._history.clear()

    @property
    def depth(self) -> float:
        """Depth of the CG, m (NED down)."""
        return self.x[2]

    def thrust_N(self) -> list[float]:
        """Current thrust of each motor, N (signed along its axis, ``reverse_thrust_ratio``
        applied)."""
        rr = self.reverse_thrust_ratio
        return [c * v * abs(v) * (rr if v < 0 else 1.0)
                for c, v in zip(self._C, self.motor_volts, strict=True)]

    def truth(self) -> Truth:
        """Ground truth now."""
        (n, e, d, qw, qx, qy, qz, u, v, w, p, q, r) = self.x
        R = R_nb_flat(qw, qx, qy, qz)
        vel = (R[0] * u + R[1] * v + R[2] * w, R[3] * u + R[4] * v + R[5] * w,
               R[6] * u + R[7] * v + R[8] * w)
        return Truth(self.t, (n, e, d), (qw, qx, qy, qz), (u, v, w, p, q, r), vel, self.f_body,
                     R)

    # ---- physics -----------------------------------------------------------------------

    def buoyancy_N(self, depth: float) -> float:
        """Buoyancy at CG depth ``depth`` m (:func:`rovcore.model.submerged_fraction`), N."""
        return (self._B0 + self.buoyancy_offset_N) * submerged_fraction(self.vehicle, depth)

    def _f(self, x, tau, current):
        """dx/dt for the integrator (see the module docstring)."""
        _, _, d, qw, qx, qy, qz, u, v, w, p, q, r = x
        R00, R01, R02, R10, R11, R12, R20, R21, R22 = R_nb_flat(qw, qx, qy, qz)
        if current is None:
            nu_c = None
        else:  # R_nb^T v_c: the current seen in the body frame
            cn, ce, cd = current
            nu_c = (R00 * cn + R10 * ce + R20 * cd, R01 * cn + R11 * ce + R21 * cd,
                    R02 * cn + R12 * ce + R22 * cd, 0.0, 0.0, 0.0)
        return (R00 * u + R01 * v + R02 * w,
                R10 * u + R11 * v + R12 * w,
                R20 * u + R21 * v + R22 * w,
                -0.5 * (qx * p + qy * q + qz * r),
                0.5 * (qw * p + qy * r - qz * q),
                0.5 * (qw * q + qz * p - qx * r),
                0.5 * (qw * r + qx * q - qy * p)) + self._nu_dot(
            (R20, R21, R22), (u, v, w, p, q, r), tau, nu_c, self.buoyancy_N(d))

    def step(self, volts_cmd) -> None:
        """Advance one integration step ``dt`` with motor voltage commands (V, per motor)."""
        mv = self.motor_volts
        rr = self.reverse_thrust_ratio
        if rr == 1.0:
            ut = [v * abs(v) for v in mv]
        else:  # C > 0, so a negative voltage is a negative thrust
            ut = [v * abs(v) if v >= 0 else rr * v * abs(v) for v in mv]
        tau = []
        for row in self._B_sparse:
            acc = 0.0
            for j, b in row:
                acc += b * ut[j]
            tau.append(acc)
        current = self._current_ned if any(self._current_ned) else None
        if self.tether_drag_coeff > 0.0:
            self._add_tether(tau)
        h = self.dt
        x = self.x
        f = self._f
        k1 = f(x, tau, current)
        hist = self._history
        if len(hist) == 3:  # Adams-Bashforth 4
            f1, f2, f3 = hist
            h24 = h / 24.0
            x = [xi + h24 * (55.0 * a - 59.0 * b + 37.0 * c - 9.0 * d)
                 for xi, a, b, c, d in zip(x, k1, f1, f2, f3, strict=True)]
            hist.pop()
        else:  # RK4, with tau held over the step
            k2 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k1, strict=True)], tau, current)
            k3 = f([xi + 0.5 * h * ki for xi, ki in zip(x, k2, strict=True)], tau, current)
            k4 = f([xi + h * ki for xi, ki in zip(x, k3, strict=True)], tau, current)
            h6 = h / 6.0
            x = [xi + h6 * (a + 2.0 * b + 2.0 * c + d)
                 for xi, a, b, c, d in zip(x, k1, k2, k3, k4, strict=True)]
        hist.insert(0, k1)
        n = 1.0 / math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
        x[3] *= n
        x[4] *= n
        x[5] *= n
        x[6] *= n
        self.x = x
        self.t += h
        lag = self._lag  # the motors move towards their commands (exact first-order lag)
        for i, vc in enumerate(volts_cmd):
            mv[i] += (vc - mv[i]) * lag

    def tether_force_ned(self) -> tuple[float, float, float]:
        """The tether's drag now, N, NED: −k · max(d, 0) · |v_r| v_r (module docstring)."""
        return self._tether_ned(R_nb_flat(*self.x[3:7]))

    def _tether_ned(self, R) -> tuple[float, float, float]:
        """:meth:`tether_force_ned` with R_nb (of the state now) already at hand."""
        x = self.x
        u, v, w = x[7:10]
        cn, ce, cd = self._current_ned
        vn = R[0] * u + R[1] * v + R[2] * w - cn
        ve = R[3] * u + R[4] * v + R[5] * w - ce
        vd = R[6] * u + R[7] * v + R[8] * w - cd
        s = -self.tether_drag_coeff * max(x[2], 0.0) * math.sqrt(vn * vn + ve * ve + vd * vd)
        return s * vn, s * ve, s * vd

    def _add_tether(self, tau: list[float]) -> None:
        """Add τ_t = [f_t; r_t × f_t] of the tether drag, body axes, to ``tau``."""
        R = R_nb_flat(*self.x[3:7])
        fn, fe, fd = self._tether_ned(R)
        fx = R[0] * fn + R[3] * fe + R[6] * fd  # R_nbᵀ f
        fy = R[1] * fn + R[4] * fe + R[7] * fd
        fz = R[2] * fn + R[5] * fe + R[8] * fd
        xt = self.tether_x  # r_t = (x_t, 0, 0): r_t × f = (0, −x_t f_z, x_t f_y)
        tau[0] += fx
        tau[1] += fy
        tau[2] += fz
        tau[4] -= xt * fz
        tau[5] += xt * fy

    def advance(self, duration_s: float, volts_cmd) -> None:
        """Advance ``duration_s`` (a whole number of steps) and update the specific force.

        The accelerometer sees the mean acceleration over the interval, as the
        MPU-6000's low-pass filter averages it: f = Δν₁/Δt + ω × v − R_nbᵀ g.
        """
        nu0 = self.x[7:10]
        n = max(1, round(duration_s / self.dt))
        if self.push_body_mps2 is not None:  # the push's Δv, given at once, in f below
            ax, ay = self.push_body_mps2
            T = n * self.dt
            self.x[7] += ax * T
            self.x[8] += ay * T
            self._history.clear()
        for _ in range(n):
            self.step(volts_cmd)
        if self.world is not None:
            self._collide()
        x = self.x
        u, v, w, p, q, r = x[7:13]
        T = n * self.dt
        R = R_nb_flat(*x[3:7])
        g = self.vehicle.g
        self.f_body = ((u - nu0[0]) / T + q * w - r * v - R[6] * g,
                       (v - nu0[1]) / T + r * u - p * w - R[7] * g,
                       (w - nu0[2]) / T + p * v - q * u - R[8] * g)

    def volts_from_codes(self, codes, relays_on, bus_volts: float) -> list[float]:
        """Motor voltages from driver codes (dead band, saturation), 0 V where the relay is off."""
        table, lo, hi = self._volts_per_bus, self.vehicle.code_min, self.vehicle.code_max
        fractions = [table[(c if c < hi else hi) - lo] if c >= lo else table[0] for c in codes]
        return [v * bus_volts if on else 0.0 for v, on in zip(fractions, relays_on, strict=True)]

    def _collide(self) -> None:
        x = self.x
        R = R_nb_flat(*x[3:7])
        half = self.vehicle.length / 2 - self._radius
        # Skip the detailed check while the CG is farther from everything than the hull
        # reaches; the clearance is recomputed only after the CG has moved half of the margin.
        dn, de, dd = x[0] - self._safe_at[0], x[1] - self._safe_at[1], x[2] - self._safe_at[2]
        if dn * dn + de * de + dd * dd < self._safe_r2:
            return
        margin = self.world.clearance((x[0], x[1], x[2])) - self.vehicle.length / 2
        if margin > 0.02:
            self._safe_at, self._safe_r2 = (x[0], x[1], x[2]), (margin / 2) ** 2
            return
        self._safe_r2 = 0.0
        points = [(x[0] + R[0] * s, x[1] + R[3] * s, x[2] + R[6] * s)
                  for s in (-half, -half / 2, 0.0, half / 2, half)]
        hits = self.world.contacts(points, self._radius)
        if not hits:
            return
        self.collisions += 1
        u, v, w = x[7:10]
        vel = [R[0] * u + R[1] * v + R[2] * w, R[3] * u + R[4] * v + R[5] * w,
               R[6] * u + R[7] * v + R[8] * w]
        push = [0.0, 0.0, 0.0]
        for normal, depth in hits:
            for i in range(3):  # the deepest contact along each axis decides the push
                want = normal[i] * depth
                if abs(want) > abs(push[i]):
                    push[i] = want
            into = sum(vel[i] * normal[i] for i in range(3))
            if into < 0:  # inelastic: the velocity into the surface is removed
                vel = [vel[i] - into * normal[i] for i in range(3)]
        self._history.clear()  # the state jumped: restart the multistep history
        x[0] += push[0]
        x[1] += push[1]
        x[2] += push[2]
        x[7] = R[0] * vel[0] + R[3] * vel[1] + R[6] * vel[2]
        x[8] = R[1] * vel[0] + R[4] * vel[1] + R[7] * vel[2]
        x[9] = R[2] * vel[0] + R[5] * vel[1] + R[8] * vel[2]
