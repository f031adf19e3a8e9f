"""Thrust allocation: generalized force τ → motor voltages → driver codes (docs/vehicle.md,
"Thrust allocation", and the allocation matrix in "4. Thrusters").

    τ = (X, Y, Z, M, N) = C_u ũ,   ũ_i = u_i |u_i|  (V²),   so   ũ = C_u⁻¹ τ,  u = sign(ũ)√|ũ|

C_u comes from the thruster geometry in ``rovcore/vehicle.toml`` (five thrusters, five
controllable DOF: roll is not).  Each motor can give at most |ũ_i| ≤ V_bus².

**Saturation keeps the most important DOF.**  When a demand exceeds what the motors can give,
the DOF are served in priority order, each taking what the higher ones left:

1. heave Z and pitch M — depth and a level attitude are what keep the vehicle safe;
2. yaw N;
3. sway Y;
4. surge X.

When the whole demand fits (the usual case) it is served as it is, ũ = C_u⁻¹ τ.  Within a
level the demand keeps its direction (it is scaled, never clipped motor by motor), so a
saturated depth-and-pitch demand still pushes in the right combination.  A level that does not
fit at all gets the largest fraction that does.

**Faulty thrusters** (:meth:`Allocator.fly_with`): when the autopilot judges a thruster dead,
weak or wired backwards (:mod:`estimator.thrusters`), the allocation scales its column of C_u by
what it gives and serves the DOF the others can, giving up the rest: one vertical left holds
the depth, and the pitch is left to the restoring moment, with the heave limited so that it
tips the vehicle no more than :data:`PITCH_GIVEN_UP_MAX_RAD` at rest.

**Reversed motors** (``MOTn_DIRECTION`` = -1, ArduSub's parameter): every controller and the
motor test give codes in the vehicle file's sense (a code above the stop pushes along the
thruster's ``direction``); :class:`MotorDirections` mirrors the codes of a reversed motor about
the stop, in volts (:func:`reversed_code`), as the last step before they are sent.  That is the
one place, so every mode and the motor test honour it alike.
"""

from __future__ import annotations

import math

import numpy as np

from control.config import param_reader
from rovcore import model
from rovcore.params import ParamRegistry
from rovcore.vehicle import Vehicle

#: Index of each DOF in the 5-vector τ = (X, Y, Z, M, N).
X, Y, Z, M, N = range(5)
PRIORITY = ((Z, M), (N,), (Y,), (X,))
#: rad: with the pitch given up (one vertical left), the heave is limited so that its moment
#: tips the vehicle no further than this at rest (:meth:`Allocator.fly_with`)
PITCH_GIVEN_UP_MAX_RAD = math.radians(15.0)


class Allocator:
    """Maps τ (X, Y, Z, M, N) to motor voltages and codes, with prioritized saturation.

    Plain floats throughout: at 5×5, numpy's per-call overhead costs more than the arithmetic,
    and this runs every control step on the onboard PC.

    Parameters
    ----------
    vehicle : Vehicle
        Thruster geometry and coefficients, and the code range.
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.C_u = model.C_u(vehicle)
        self.C_u_inv = np.linalg.inv(self.C_u)
        self._n = len(self.C_u_inv)
        self.saturated = False  #: whether the last allocation had to scale a level down
        #: each motor's effectiveness allocated for (:meth:`fly_with`), 1 as modelled
        self.effectiveness = (1.0,) * self._n
        self.given_up: tuple[int, ...] = ()  #: the DOF no motor left can serve, X..N indices
        self.heave_limit_N = math.inf  #: |Z| allowed, N (finite when the pitch is given up)
        self._use(self.C_u_inv.tolist())

    def _use(self, inv: list[list[float]]) -> None:
        """Allocate with ``inv`` (ũ = inv τ, n × 5)."""
        n = self._n
        # Per priority level, the columns of inv it uses: u~ = sum_j col_j tau_j.
        self._levels = [[(j, [inv[i][j] for i in range(n)]) for j in dofs] for dofs in PRIORITY]
        self._rows = inv

    def fly_with(self, effectiveness=None) -> tuple[int, ...]:
        """Allocate for thrusters that do not push as modelled.

        Each motor's column of C_u is scaled by its effectiveness: 0 a dead one (it gets
        nothing), 0.5 one at half its thrust (it is driven harder, and saturates sooner), -1 one
        wired backwards (it is driven the other way).  The DOF the motors left can still serve
        are kept in the order Z, M, N, Y, X, each only if it adds to what the kept ones can do
        (the rank of C_u over them grows); the rest are given up: with one vertical left it
        keeps the depth and gives up the pitch, with one lateral the yaw and not the sway,
        without the main thruster the surge.

        A given-up pitch is held by the restoring moment alone, (z_g W - z_b B) sin θ, against
        the moment the one vertical's heave gives; so the heave is limited to what keeps that
        within :data:`PITCH_GIVEN_UP_MAX_RAD` at rest (:attr:`heave_limit_N`).  Without the
        limit a 0.5 m depth step tipped the vehicle to 87°.

        Parameters
        ----------
        effectiveness : sequence of float, optional
            Per motor (T, yf, yr, zf, zr), 1 as modelled; None: all as modelled.

        Returns
        -------
        tuple of int
            The DOF given up (indices of τ: X, Y, Z, M, N = 0..4).
        """
        h = np.ones(self._n) if effectiveness is None else np.asarray(effectiveness, float)
        self.effectiveness = tuple(float(x) for x in h)
        left = [i for i in range(self._n) if h[i] != 0.0]
        C = self.C_u * h  # what each motor's ũ really gives
        kept: list[int] = []
        for dof in (Z, M, N, Y, X):
            trial = kept + [dof]
            if left and np.linalg.matrix_rank(C[np.ix_(trial, left)]) == len(trial):
                kept = trial
        inv = np.zeros((self._n, 5))
        if kept:
            inv[np.ix_(left, kept)] = np.linalg.pinv(C[np.ix_(kept, left)])  # exact on kept
        self.given_up = tuple(d for d in range(5) if d not in kept)
        self.heave_limit_N = math.inf
        if Z in kept and M in self.given_up:
            pitch_per_heave = abs((C @ inv)[M, Z])  # N m of pitch moment per N of heave
            stiffness = -self.vehicle.r_b[2] * self.vehicle.B  # z_g W - z_b B, the CG at 0
            if pitch_per_heave > 1e-9:
                self.heave_limit_N = stiffness * math.sin(PITCH_GIVEN_UP_MAX_RAD) / pitch_per_heave
        self._use(inv.tolist())
        return self.given_up

    def u_tilde(self, tau, v_bus: float) -> list[float]:
        """ũ = u|u| per motor for ``tau``, within ±v_bus², V² (see the module docstring)."""
        limit = v_bus * v_bus
        self.saturated = False
        t0, t1, t2, t3, t4 = tau
        if not -self.heave_limit_N <= t2 <= self.heave_limit_N:
            t2 = math.copysign(self.heave_limit_N, t2)
            tau = (t0, t1, t2, t3, t4)
            self.saturated = True
        total = [a * t0 + b * t1 + c * t2 + d * t3 + e * t4 for a, b, c, d, e in self._rows]
        if all(-limit <= x <= limit for x in total):
            return total
        total = [0.0] * self._n
        for level in self._levels:
            part = [0.0] * self._n
            for j, column in level:
                t = tau[j]
                if t:
                    for i, c in enumerate(column):
                        part[i] += c * t
            scale = _largest_fit(total, part, limit)
            if scale < 1.0:
                self.saturated = True
            total = [a + scale * b for a, b in zip(total, part, strict=True)]
        return total

    def volts(self, tau, v_bus: float) -> list[float]:
        """Motor voltages for ``tau`` (N, N m), V."""
        return [math.copysign(math.sqrt(abs(x)), x) for x in self.u_tilde(tau, v_bus)]

    def tau(self, volts) -> np.ndarray:
        """What voltages give: C_u (u|u|), (X, Y, Z, M, N)."""
        u = np.asarray(volts, dtype=float)
        return self.C_u @ (u * np.abs(u))

    def codes(self, tau, v_bus: float) -> list[int]:
        """Driver codes 0–255 for ``tau``; a non-finite τ or bus voltage gives all-stop."""
        if not (all(math.isfinite(t) for t in tau) and math.isfinite(v_bus) and v_bus > 0):
            return [self.vehicle.code_stop] * self._n
        return volts_to_codes(self.vehicle, self.volts(tau, v_bus), v_bus)


def volts_of_fraction(fraction: float, v_bus: float) -> float:
    """The motor voltage, V, for a thrust ``fraction`` of full thrust (clipped to [-1, 1]):
    thrust goes as u|u|, so u = v_bus sign(f) √|f| (v_bus in V)."""
    return v_bus * math.copysign(math.sqrt(min(abs(fraction), 1.0)), fraction)


def volts_to_codes(vehicle: Vehicle, volts, v_bus: float) -> list[int]:
    """Driver codes for motor voltages, as :func:`rovcore.model.volts_to_code` on plain floats.

    Rounded to the nearest code and clamped; a NaN gives the stop code.
    """
    stop, hi, lo = vehicle.code_stop, vehicle.code_max, vehicle.code_min
    up, down = (hi - stop) / v_bus, (stop - lo) / v_bus
    band = vehicle.deadband_codes
    out = []
    for v in volts:
        if v != v:  # NaN never moves a motor
            out.append(stop)
            continue
        c = stop + v * (up if v >= 0 else down)
        c = math.floor(c + 0.5) if abs(c) < 1e9 else (hi if c > 0 else lo)
        if -band <= c - stop <= band:  # the motor does not turn there: send the stop itself
            c = stop
        out.append(hi if c > hi else (lo if c < lo else int(c)))
    return out


class ReversalGuard:
    """Keeps a motor from reversing for a small push the other way.

    A motor that pushes one way keeps its direction while the other way asks for no more than
    ``hyst_codes`` beyond the dead band; it gets the stop code instead.  Near zero thrust the
    square-root map makes a fraction of a newton many codes (the vertical thrusters trim about
    1 N each), so noise on the estimate would flip the propeller back and forth for nothing:
    at 8 codes the force given up is at most C·(11/127·V_bus)² ≈ 0.4 N per motor.

    Parameters
    ----------
    n_motors : int
    """

    def __init__(self, n_motors: int) -> None:
        self.direction = [0] * n_motors  #: per motor: +1, −1, or 0 (not pushed since reset)

    def reset(self) -> None:
        """Forget the directions (on entering a mode)."""
        self.direction = [0] * len(self.direction)

    def apply(self, vehicle: Vehicle, codes: list[int], hyst_codes: float) -> list[int]:
        """``codes`` with small reversals replaced by the stop code."""
        stop, band = vehicle.code_stop, vehicle.deadband_codes
        limit = band + hyst_codes
        direction = self.direction
        out = []
        for i, c in enumerate(codes):
            d = c - stop
            now = 1 if d > band else (-1 if d < -band else 0)
            if now:
                if now != direction[i] and direction[i] and -limit <= d <= limit:
                    c = stop  # a small push the other way: not worth reversing the propeller
                else:
                    direction[i] = now
            out.append(c)
        return out


def reversed_code(vehicle: Vehicle, code: int) -> int:
    """The code that drives a motor at the opposite voltage of ``code`` (its mirror about the
    stop code, in volts: the code range is 127 codes below the stop and 128 above).

    ``reversed_code(v, 255) == 0``, ``reversed_code(v, 160) == 94``; the stop stays the stop,
    and a code within the dead band stays within it.
    """
    stop, hi, lo = vehicle.code_stop, vehicle.code_max, vehicle.code_min
    if code >= stop:
        mirrored = stop - (code - stop) * (stop - lo) / (hi - stop)
    else:
        mirrored = stop + (stop - code) * (hi - stop) / (stop - lo)
    c = math.floor(mirrored + 0.5)
    return hi if c > hi else (lo if c < lo else c)


class MotorDirections:
    """Which motors are reversed, and the codes to send for codes in the vehicle file's sense
    (module docstring).

    Parameters
    ----------
    directions : sequence of float
        Per motor, as ``MOT1_DIRECTION`` … ``MOT5_DIRECTION``: negative reversed, else as wired.
    vehicle : Vehicle
        The code range.
    """

    def __init__(self, directions, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        #: per motor, 1.0 as wired or -1.0 reversed
        self.signs = tuple(-1.0 if d < 0 else 1.0 for d in directions)
        if len(self.signs) != vehicle.n_thrusters:
            raise ValueError(f"{len(self.signs)} motor directions for "
                             f"{vehicle.n_thrusters} thrusters")
        self._any_reversed = -1.0 in self.signs

    @classmethod
    def from_params(cls, params: ParamRegistry, vehicle: Vehicle) -> MotorDirections:
        """The directions the ``motors`` group says now (a snapshot).

        Raises
        ------
        ParamError
            If a ``MOTn_DIRECTION`` is missing, naming it.
        """
        read = param_reader(params, cls.__name__)
        return cls([read(f"MOT{i + 1}_DIRECTION") for i in range(vehicle.n_thrusters)], vehicle)

    def wire(self, codes) -> list[int]:
        """The codes to send: those of reversed motors mirrored, the others as they are."""
        if not self._any_reversed:
            return list(codes)
        v = self.vehicle
        return [reversed_code(v, c) if s < 0 else c
                for c, s in zip(codes, self.signs, strict=True)]


def _largest_fit(base, part, limit: float) -> float:
    """The largest s in [0, 1] with |base + s·part| ≤ limit elementwise (base already fits)."""
    s = 1.0
    for b, p in zip(base, part, strict=True):
        if p > 0 and b + p > limit:
            s = min(s, (limit - b) / p)
        elif p < 0 and b + p < -limit:
            s = min(s, (-limit - b) / p)
    return max(0.0, s)
