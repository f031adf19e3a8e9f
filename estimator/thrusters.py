"""Thruster health from the vehicle's own model: does each thruster push as it is told?

The motors' voltages are known (the autopilot sends their codes; :class:`rovcore.model.Motors`
lags them as the motors do), so each thruster's generalized force, φ_i = B_i u_i|u_i| (the
column of the thruster matrix B times ũ_i), is known too, if the thruster works. The motion
says what the thrusters really gave, through Fossen's equation solved for τ:

    τ_meas = M ν̇ + C(ν) ν + D(ν) ν + g(η)

with ν̇ measured: the linear part from the accelerometer (the specific force, gravity added back
at the estimated attitude, ω × v taken out), the angular part from the change of the
estimator's rates. Each thruster has an effectiveness h_i (1 as modelled, 0 dead, 0.5 half its
thrust, −1 wired backwards):

    τ_meas ≈ Σ_i h_i φ_i + d,

d what the model misses that changes slowly (a current, a buoyancy change, a trim, an
accelerometer bias, the drag's error at a steady speed), per row. h and d are estimated
together, by a Kalman filter over blocks of :data:`BLOCK_S` (the mean of their frames: less
noise, less work) and the five controllable degrees of freedom X, Y, Z, M, N: h with
forgetting (:data:`MEMORY_S`), d a random walk as fast as :data:`D_TAU_S` (the surge row's
faster, :data:`SURGE_D_TAU_S`). So a thrust that holds still is not told from d, and h is
learned from the *changes* of the thrust and of the motion; but unlike a high-pass of both
sides (which this replaced), the thrust and motion before a fault do not linger in what the
fit compares after it: a high-pass remembered the pre-fault regime for seconds, and a dead aft
lateral whose demand then reversed read 0.2-0.3, "weak". The accelerometer's y measures the
sway: it is what tells the fore lateral from the aft one when they turn the vehicle together.

**Judging.** A thruster whose thrust does not change cannot be judged: its h_i's spread grows
as the fit forgets (up to :data:`PRIOR_SD` about its baseline, where a change of the fit puts
it back), and h_i is judged only when the data pin it to :data:`JUDGED_SD` or
better. :attr:`ThrusterHealth.since` is when its demand first exceeded :data:`DEMAND_N`.

**The margin against model error.** A perturbed plant (each coefficient ±25 %) makes a healthy
thruster's h anywhere from about 0.6 to 1.6: its thrust coefficient, and the inertia that turns
force into acceleration, are both off. A weak thruster (half or less) of a plant 25 % strong
reads 0.6 too. So weak is judged against the thruster's own **baseline**, the h it had while it
was judged healthy (a slow mean, :data:`BASELINE_S`, from 1): h / baseline under
:data:`WEAK_RATIO`. Dead (h under :data:`DEAD_H`) and reversed (h under :data:`REVERSED_H`) are
far from any plant error and need no baseline. A verdict holds for :data:`VERDICT_S` before it
is given. A dead one gets nothing from the allocation, so it cannot be judged; it is tried
again after :data:`DEAD_RETRY_S` (driven as healthy, and judged afresh), then at growing
intervals while it stays dead. A weak or a reversed one is still driven (harder, or the other
way). Each is taken back when it pushes as it did when healthy again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rovcore.dynamics import Dynamics
from rovcore.kinematics import down_in_body_euler
from rovcore.vehicle import Vehicle

__all__ = ["ThrusterHealth", "ThrusterVerdict", "TrimWatch", "OK", "WEAK", "DEAD", "REVERSED",
           "RETRY"]

OK, WEAK, DEAD, REVERSED = "ok", "weak", "dead", "reversed"
RETRY = "retry"  #: not a verdict: a dead thruster is being tried again (DEAD_RETRY_S)
SEVERITY = {"": 0, WEAK: 1, DEAD: 2, REVERSED: 3}

BLOCK_S = 0.1  #: s: frames are averaged over blocks this long
#: s: how fast d follows what the model misses (its random walk gives the filter this time
#: constant on d alone). At 2 s, a model 25 % off in sway, in a turn after a strafe, put its
#: growing miss into h, and a healthy aft lateral was called dead.
D_TAU_S = 1.0
#: s: the surge row's, shorter: what the main thruster's push changes (the speed, and with it
#: the drag the model has 25 % wrong) follows its step within seconds, and a 2 s high-pass
#: read a healthy one as 0.2. Its step itself is at once: the first 0.3 s tell h.
SURGE_D_TAU_S = 0.3
MEMORY_S = 4.0  #: s: the fit forgets h with this time constant
D_START_SD2 = 4.0  #: d's first variance, in TAU_SD² (after a pause d starts anew)
PRIOR_SD = 0.5  #: the widest spread of each h: what the fit knows of it with no data
JUDGED_SD = 0.08  #: h is judged when the data pin it to this (1σ) or better
#: N: a thruster's demand beyond this starts the clock of its judgement. A fifth of its 50 N:
#: at half thrust, 6 N (a 10° turn) leaves the vehicle 2 N·m short in yaw, 4σ of what the model
#: misses, over a few tenths of a second; a weak lateral was then named only at the next turn.
DEMAND_N = 10.0
DEAD_H = 0.2  #: h under this: dead (or nearly: it gives a fifth of its thrust or less)
REVERSED_H = -0.4  #: h under this: pushing backwards (wired or mounted reversed)
WEAK_RATIO = 0.65  #: h under this share of its baseline: weak (a 50 % thruster reads 0.5)
VERDICT_S = 1.0  #: s a verdict must hold before it is given
#: s a reversed verdict must hold: a thruster pushing the wrong way makes its loop unstable,
#: and a reversed aft vertical in a dive pitched the vehicle 80° over in the 1 s of VERDICT_S
#: (then the fit, at that pitch, no longer pinned it, and it was never named); h < -0.4 is
#: far from what a plant 25 % off gives (0.6 or more)
REVERSED_VERDICT_S = 0.5
#: s: a thruster flown reversed is watched for pushing the right way again: its h walks so that
#: the fit follows it within this. Right again but still driven the other way, it makes its
#: loop unstable as a reversed one does, and the growing miss went into d (which follows in
#: D_TAU_S) while the fit kept h at -0.9: the vehicle pitched 80° over within 3 s, and the
#: thruster was taken back only after 7.5 s.
REVERSED_FOLLOW_S = 0.3
FLIP_Z = 4.0  #: σ: a thruster flown reversed is back when its h is this far beyond -REVERSED_H
#: s a weak or reversed thruster (still driven) must push as it did when healthy to be taken
#: back (a verdict of OK, given once)
RECOVERED_S = 2.0
#: s: a dead thruster gets nothing, so it can never be judged again; this long after its
#: verdict it is tried again (driven as healthy, judged afresh), and after each trial that finds
#: it still dead twice as long, up to DEAD_RETRY_MAX_S. One that came back (a loose connector
#: that holds again, a fault of the SITL's table that ended) was flown around for good: its
#: partner then served alone, and a second fault of that partner left no thruster for its DOF.
DEAD_RETRY_S = 30.0
DEAD_RETRY_MAX_S = 240.0
#: s: the time constant of the baseline's mean (over the blocks its h is judged in). At 30 s,
#: one cycle of the bench's manoeuvres left a main thruster's baseline at 1.15 where it read
#: 1.33 (its plant 25 % off), and its fault at half thrust (0.77) was never called weak.
BASELINE_S = 10.0
BASELINE_RANGE = (0.6, 1.6)  #: the baseline stays within what a ±25 % plant can give
#: 1σ of τ_meas per block beyond h and d, for X, Y, Z (N) and M, N (N m): what the model
#: misses in the manoeuvres of bench/thruster_faults.py (measured with a high-pass of 2 s in
#: place of d: 0.6-0.8, 1.1-1.4, 3.9-5.3, 0.3-0.4, 0.1-0.5 on the nominal plant and two
#: perturbed by ±25 %; X 0.33-0.43 since its shorter high-pass and the tilt at the block's
#: middle). Z is the worst: the heave speed comes from the depth rate, and its drag
#: (Z_|w|w = 175 kg/m) from that.
TAU_SD = (0.5, 1.4, 5.0, 0.4, 0.4)
#: A change (a thruster just failed): the fit's recent misfit, a mean of the weighted squared
#: prediction errors over CHANGE_S, beyond CHANGE_CHI2 per row makes it forget what it knew
#: (down to FORGET_TO of it), so that it learns the new state from the data since, not a blend
#: of before and after (which reads a reversed thruster as dead, and its partner as faulty;
#: at 2 %, what a well-pinned fit knew still read a dead lateral as 0.3).
CHANGE_S = 0.3
CHANGE_CHI2 = 6.0
FORGET_TO = 0.002
#: A block whose misfit is beyond BUMP_CHI2 per row (a healthy block's is about 1, a bump
#: against a wall gave 100) is held back; if BUMP_BLOCKS follow it, it is a change (above), and
#: for CHANGE_LEARN_S after one every block is fitted; if not, it was a bump and is dropped.
BUMP_CHI2 = 25.0
BUMP_BLOCKS = 3
CHANGE_LEARN_S = 1.0
#: A fault is a change or two (a reversed thruster passes through dead), and a plant 25 % off
#: its model makes up to four in 10 s of steps; a vehicle grinding along a wall, or on a
#: snagged tether, changes all the time, since no h explains its motion (15 in 20 s). With
#: more than UNSETTLED_CHANGES changes in the last UNSETTLED_S, no verdict is given but
#: "reversed" (see _judge). A steady push into a wall looks like a dead thruster to any fit
#: of thrust against motion: the wall takes the thrust.
UNSETTLED_S = 10.0
UNSETTLED_CHANGES = 5
TILT_FROM_GYRO_S = 10.0  #: s: below this the tilt is the gyro's, above it the estimator's
#: s: the sway speed is the model's, corrected by the measured sway acceleration's departure
#: from the model's, forgotten over this (a complementary filter: the accelerometer says what
#: changed in the last second, the model what holds; a tilt error of 0.3°, 0.05 m/s² of sway
#: acceleration, moves it by 0.05 m/s at most). Without it a dead lateral read 0.3: the model's
#: sideslip, driven as if it pushed, put the missing sway drag back into its share.
SWAY_TAU_S = 1.0
DOF = (0, 1, 2, 4, 5)  #: rows of the 6-DOF τ that the thrusters control (roll is not)


@dataclass(frozen=True)
class ThrusterVerdict:
    """What :class:`ThrusterHealth` says of one thruster.

    Attributes
    ----------
    index : int
        The thruster (motor) index, 0-based.
    name : str
        Its name in the vehicle file.
    verdict : str
        :data:`WEAK`, :data:`DEAD` or :data:`REVERSED`; :data:`OK` from :meth:`take_new` when
        a faulty one is taken back (:data:`RECOVERED_S`), :data:`RETRY` when a dead one is
        tried again (:data:`DEAD_RETRY_S`).
    h : float
        Its effectiveness when judged (1 = as modelled).
    t_s : float
        Board time of the verdict, s.
    news : bool
        Whether the pilot is told: not a trial, nor a trial's finding that a dead one is still
        dead (the allocation changes all the same).
    """

    index: int
    name: str
    verdict: str
    h: float
    t_s: float
    news: bool = True


class ThrusterHealth:
    """Each thruster's effectiveness, learned from the motion it causes; verdicts on faults.

    Parameters
    ----------
    vehicle : Vehicle
        The model: mass, inertia, added mass, damping, restoring forces, thruster geometry.

    Notes
    -----
    Feed every board frame to :meth:`step`. Read :attr:`h`, :attr:`sd`, :attr:`verdicts`
    (a dict by thruster index of the thrusters judged faulty) and :meth:`take_new` (verdicts
    not yet taken, for the autopilot's STATUSTEXT and status bit).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self.names = tuple(vehicle.thruster_names)
        self._dyn = Dynamics(vehicle)
        n = len(self.names)
        self._n = n
        self._B6 = np.asarray(self._dyn.B_u)  # 6 × n, N/V² and N m/V²
        self._B = self._B6[list(DOF), :]  # the controllable rows
        self._M = np.array([self._dyn.M_diag[j] for j in DOF])  # kg and kg m²
        self._w = 1.0 / np.square(TAU_SD)  # the rows' weights
        self._d_tau_s = np.array([SURGE_D_TAU_S] + [D_TAU_S] * (len(DOF) - 1))
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new dive): h back to 1, no verdicts."""
        n = self._n
        self.h = np.ones(n)  #: each thruster's effectiveness now (1 = as modelled)
        self.sd = np.full(n, PRIOR_SD)  #: its 1σ
        self.baseline = np.ones(n)  #: its effectiveness while judged healthy
        self.judged = np.zeros(n, dtype=bool)  #: whether the data pin h now
        self.since = [math.nan] * n  #: board s its demand first exceeded DEMAND_N
        self.verdicts: dict[int, ThrusterVerdict] = {}
        self.trying: set[int] = set()  #: dead ones being tried again (DEAD_RETRY_S)
        self.trials = 0  #: trials of dead ones so far
        self._retry_after = [DEAD_RETRY_S] * n
        self._retry_at = [math.inf] * n  # board s of each dead one's next trial
        self._faulty = np.zeros(n, dtype=bool)  # those with a verdict
        self._healthy = np.ones(n)  # a faulty one's baseline before its verdict
        self._new: list[ThrusterVerdict] = []
        self._suspect = [("", math.nan)] * n  # (verdict, since) not yet held VERDICT_S
        self._x = None  # the fit's state: h, then d (the slow misses, per row); None: anew
        self._P = None  # its covariance
        self._block = None  # the block being summed
        self._dv = 0.0  # m/s: the accelerometer's correction of the model's sway speed
        self._uv = None  # (u, v), m/s: the surge and sway speeds of the model (see _fit)
        self._bumps = 0  # blocks held back in a row (BUMP_CHI2)
        self._changed_at: list[float] = []  # board s of the changes in the last UNSETTLED_S
        self._settled = True  # whether the last block was settled (UNSETTLED_CHANGES)
        self._no_bump_until = -math.inf  # board s: after a change, every block is fitted
        self._tilt = None  # [roll, pitch], rad: the complementary filter's
        self._misfit = 0.0  # the recent weighted squared prediction error per row
        self.changes = 0  #: times a change made the fit forget
        self.misfit_sum = np.zeros(len(DOF))  #: Σ of the squared prediction errors, per row
        self.misfit_n = 0
        self._t_block = math.nan

    def pause(self) -> None:
        """Not judging now (disarmed, at the surface): the block being summed is dropped, and
        d starts again when judging resumes."""
        self._block = None
        self._x = None  # d starts again from the first block
        self._tilt = None
        self._uv = None
        self._dv = 0.0

    # ---- per frame -----------------------------------------------------------------------

    def step(self, t_s: float, volts, acc_m_s2, estimate) -> None:
        """One board frame.

        Parameters
        ----------
        t_s : float
            Board time, s.
        volts : sequence of float
            The motors' voltages in the vehicle file's sense (:attr:`rovcore.model.Motors.volts`),
            V: what each thruster gives if it works.
        acc_m_s2 : sequence of 3 float or None
            The accelerometer's specific force, body frame, m/s² (None or NaN: missing).
        estimate : rovcore.state.Estimate
            The estimator's attitude, rates, surge speed and depth rate.
        """
        if acc_m_s2 is None or not all(a == a for a in acc_m_s2) or not estimate.finite():
            self._block = None  # a block with a gap in it is dropped
            return
        blk = self._block
        if blk is None:
            self._block = blk = _Block(t_s, estimate, self._n)
            self._t_block = t_s
        blk.add(volts, acc_m_s2, estimate)
        for i, u in enumerate(volts):
            if self.since[i] != self.since[i]:
                f = self.vehicle.thruster_C[i] * u * u
                if f > DEMAND_N:
                    self.since[i] = t_s
        if t_s - self._t_block >= BLOCK_S - 1e-9:
            self._block = None
            self._fit(blk, estimate)
            self._judge(t_s)

    # ---- the fit ---------------------------------------------------------------------------

    def _fit(self, blk: _Block, est_end) -> None:
        """One block into the fit: τ_meas (module docstring) and each thruster's φ."""
        k = 1.0 / blk.n
        dt = est_end.t_s - blk.est0.t_s  # from the first frame to the last: for the rates' change
        if dt <= 0.0:
            return
        # the block's length, one frame more: what the tilt and the speeds are integrated over
        # (with dt the tilt turned 10 % less than the vehicle, and lagged 0.4° in a dive)
        span = dt * blk.n / (blk.n - 1)
        f = (blk.f * k).tolist()  # plain floats: no numpy scalar is kept in the state
        # Roll and pitch for gravity's share of the specific force: the estimator's, but its
        # fast part from the gyro (a complementary filter, TILT_FROM_GYRO_S). The estimator
        # fuses the accelerometer's y as a gravity reference, so a sway acceleration (what
        # tells the laterals apart) leaks into its roll and would vanish from f + g_b.
        e0 = blk.est0
        a = min(1.0, span / TILT_FROM_GYRO_S)
        if self._tilt is None:
            self._tilt = [e0.roll_rad, e0.pitch_rad]
        tilt = self._tilt
        p_m, q_m, r_m = (blk.rates * k).tolist()
        # Euler-angle rates, Θ̇ = T(Θ) ω: in a turn with the bow down a few degrees, r tan θ is
        # as large as p, and integrating p alone put the roll 0.3° off (8 N in the sway row)
        s0, c0 = math.sin(tilt[0]), math.cos(tilt[0])
        roll_rate = p_m + (q_m * s0 + r_m * c0) * math.tan(tilt[1])
        pitch_rate = q_m * c0 - r_m * s0
        # gravity's share at the tilt of the block's middle, where its mean specific force is:
        # at its end, half a block late, it put 0.3° of a 6°/s pitch-up (a depth step) into
        # the surge row, 2.6 N, as much as the main thruster's push
        mid = (tilt[0] + 0.5 * roll_rate * span, tilt[1] + 0.5 * pitch_rate * span)
        tilt[0] += roll_rate * span + a * (est_end.roll_rad - tilt[0])
        tilt[1] += pitch_rate * span + a * (est_end.pitch_rad - tilt[1])
        down = down_in_body_euler(mid[0], mid[1])
        g = self.vehicle.g
        w = blk.w * k
        p, q, r = (blk.rates * k).tolist()
        # The surge and sway speeds: the model's, driven by the thrust each thruster is taken
        # to give (below), the sway's corrected by the accelerometer (SWAY_TAU_S). Nothing
        # measures them: the estimator's surge was 0.13 m/s off in a cruise, and a plain
        # integral of the measured sway acceleration took the wrong sign within seconds (a tilt
        # error of 0.3° reads as 0.05 m/s² of it). The speeds in a turn at speed (a sideslip of
        # 0.2 m/s) are what the Munk moment and the sway drag are made of, and wrong, they
        # called a healthy lateral weak.
        if self._uv is None:
            self._uv = (e0.surge_m_s, 0.0)
        u, v_model = self._uv
        v = v_model + self._dv
        # body-frame linear acceleration: f + g_b − ω × v
        a_lin = (f[0] + g * down[0] - (q * w - r * v),
                 f[1] + g * down[1] - (r * u - p * w),
                 f[2] + g * down[2] - (p * v - q * u))
        a_ang = ((est_end.p_rad_s - e0.p_rad_s) / dt, (est_end.q_rad_s - e0.q_rad_s) / dt,
                 (est_end.r_rad_s - e0.r_rad_s) / dt)
        nu = (u, v, w, p, q, r)
        # ν̇ of the model without thrust; τ_meas = M (ν̇_meas − ν̇_0) on the diagonal M
        nd0 = self._dyn.nu_dot_floats(down, nu, (0.0,) * 6)
        acc = a_lin + a_ang
        y = self._M * np.array([acc[j] - nd0[j] for j in DOF])
        phi = self._B * (blk.utilde * k)  # 5 × n: each thruster's τ if it works
        if not (np.isfinite(y).all() and np.isfinite(phi).all()):
            return  # (a non-finite speed): a NaN in the filter's state would stay for good
        n = self._n
        if self._x is None:  # the first block (of a dive, or after a pause): d from it
            self._x = np.concatenate([self.h, y - phi @ self.h])
            P = np.zeros((n + len(DOF), n + len(DOF)))
            P[:n, :n] = np.diag(np.square(self.sd))
            P[n:, n:] = np.diag(np.square(TAU_SD) * D_START_SD2)
            self._P = P
            return
        x = self._x
        e = y - phi @ x[:n] - x[n:]  # the prediction error of the fit so far (h, then d)
        chi2 = float(e @ (self._w * e)) / len(DOF)
        if chi2 > BUMP_CHI2 and self._bumps < BUMP_BLOCKS and blk.est0.t_s > self._no_bump_until:
            # A block no thruster state explains: a bump (a wall, the tether, a hand) or the
            # first blocks of a fault. It waits, and the speeds follow the accelerometer, which
            # felt the bump that the model knows nothing of.
            self._bumps += 1
            self._uv = (u + a_lin[0] * span, v_model + a_lin[1] * span)
            return
        changed = self._bumps >= BUMP_BLOCKS  # it went on: a change of the thrusters
        self._bumps = 0
        # the thrust each is taken to give: its baseline (a faulty one's: its verdict's h), or
        # the fit's h where the data pin it and it is lower (driven as healthy, a reversed main
        # thruster ran the model's surge forwards while the vehicle backed, and the r u of the
        # sway row blamed a lateral); never the fit's h above the baseline, which fed the fit's
        # errors back into the speeds
        gain = np.where(self.judged, np.clip(self.h, -1.0, self.baseline), self.baseline)
        nd = self._dyn.nu_dot_floats(down, nu,
                                     (self._B6 @ (blk.utilde * k * gain)).tolist())
        self._uv = (u + nd[0] * span, v_model + nd[1] * span)
        dv = self._dv + (a_lin[1] - nd[1]) * span
        self._dv = dv * math.exp(-span / SWAY_TAU_S)
        self.misfit_sum += e * e  # per row, for the noise figures of bench/thruster_faults.py
        self.misfit_n += 1
        self._misfit += (1.0 - math.exp(-span / CHANGE_S)) * (chi2 - self._misfit)
        lam = math.exp(-span / MEMORY_S)
        if self._misfit > CHANGE_CHI2 or changed:
            lam = FORGET_TO
            self._misfit = 0.0
            self.changes += 1
            self._changed_at.append(est_end.t_s)
            self._no_bump_until = est_end.t_s + CHANGE_LEARN_S  # learn the new state at once
        # Predict: h forgets (MEMORY_S); d walks, by the variance q per block that gives a
        # random walk seen through noise r the steady gain k = span/τ: q = r k²/(1 − k)
        self._forget(lam)  # (in place: x and P are the fit's own)
        P = self._P
        k_d = np.minimum(0.9, span / self._d_tau_s)
        P[n:, n:] += np.diag(np.square(TAU_SD) * k_d * k_d / (1.0 - k_d))
        k_h = min(0.9, span / REVERSED_FOLLOW_S)
        for i in self._flown_reversed():  # h's variance from this block alone, as d's above
            r_h = 1.0 / max(1e-12, float(self._w @ np.square(phi[:, i])))
            P[i, i] += min(PRIOR_SD * PRIOR_SD, r_h * k_h * k_h / (1.0 - k_h))
        # Update: y = φ h + d, with the noise TAU_SD
        H = np.hstack([phi, np.eye(len(DOF))])
        PHt = P @ H.T
        S = H @ PHt + np.diag(np.square(TAU_SD))
        G = np.linalg.solve(S, PHt.T).T  # the gain, P Hᵀ S⁻¹
        x += G @ (y - H @ x)
        P -= G @ PHt.T
        self._P = 0.5 * (P + P.T)
        self._publish()

    def _publish(self) -> None:
        """h, its spread and whether it is judged, from the fit's state."""
        n = self._n
        self.h = self._x[:n].copy()
        self.sd = np.sqrt(np.maximum(np.diag(self._P)[:n], 0.0))
        self.judged = self.sd < JUDGED_SD

    def _judge(self, t_s: float) -> None:
        """Verdicts from the fit, each held for VERDICT_S; the baseline of healthy ones. A
        verdict can grow worse (weak, then dead, then reversed: in a change the fit passes
        through the milder ones); a weak or reversed one that pushes as when healthy again is
        taken back (:data:`RECOVERED_S`)."""
        changed_at = self._changed_at
        while changed_at and changed_at[0] < t_s - UNSETTLED_S:
            del changed_at[0]
        settled = len(changed_at) <= UNSETTLED_CHANGES
        if settled and not self._settled:
            # What the fit learned while the vehicle tumbled or ground along a wall is not
            # the thrusters' (a healthy main thruster read 0.64 after a reversed vertical's
            # dive, pinned there while it stood idle, and was called weak once settled).
            self._forget(FORGET_TO)
        self._settled = settled
        for i in range(self._n):
            h = float(self.h[i])
            given = self.verdicts.get(i)
            trying = i in self.trying
            if given is not None and given.verdict == DEAD and not trying \
                    and t_s >= self._retry_at[i]:
                self._try_again(i, t_s)
                continue
            # A thruster that pushes the other way from what it is driven for (reversed, or one
            # driven reversed that no longer is) makes its loop unstable, and the vehicle
            # tumbles within seconds, which unsettles the fit: it is judged all the same.
            flown_reversed = given is not None and given.verdict == REVERSED
            flipped = h < REVERSED_H or (flown_reversed and h > -REVERSED_H)
            judged = self.judged[i]
            if flown_reversed and not judged:  # its h walks (REVERSED_FOLLOW_S): judged
                judged = h - FLIP_Z * float(self.sd[i]) > -REVERSED_H  # once clearly back
            if not (judged and (settled or flipped)):
                self._suspect[i] = ("", math.nan)
                continue
            if h < REVERSED_H:
                verdict = REVERSED
            elif h < DEAD_H:
                verdict = DEAD
            elif h < WEAK_RATIO * (self._healthy[i] if given else self.baseline[i]):
                verdict = WEAK
            elif given is not None:
                verdict = OK  # a faulty one pushing as it did when healthy: it may be back
            else:
                verdict = ""
                a = 1.0 - math.exp(-BLOCK_S / BASELINE_S)
                lo, hi = BASELINE_RANGE
                self.baseline[i] = min(hi, max(lo, self.baseline[i] + a * (h - self.baseline[i])))
            # (on trial, a dead one may be found weak, or still dead)
            no_worse = given is not None and SEVERITY.get(verdict, 0) <= SEVERITY[given.verdict]
            if no_worse and verdict != OK and not (trying and verdict):
                self._suspect[i] = ("", math.nan)
                continue
            held, since = self._suspect[i]
            if verdict != held:
                self._suspect[i] = (verdict, t_s)
            elif verdict == OK and t_s - since >= (
                    REVERSED_VERDICT_S if flipped else RECOVERED_S) - 1e-9:
                self._recovered_from(i, t_s)
            elif verdict and verdict != OK and t_s - since >= (
                    REVERSED_VERDICT_S if verdict == REVERSED else VERDICT_S) - 1e-9:
                again = trying and verdict == DEAD  # still dead: no news, tried later again
                v = ThrusterVerdict(i, self.names[i], verdict, h, t_s, news=not again)
                if not again:
                    self.verdicts[i] = v
                self._new.append(v)
                self._after_verdict(i, h, t_s)

    def _forget(self, lam: float) -> None:
        """The fit keeps ``lam`` of what it knew of h (exponential forgetting: its covariance
        grows by 1/lam, at most to the prior's, PRIOR_SD); a forgetting to FORGET_TO (a
        change, a verdict) also moves h back towards its baseline."""
        if self._x is None:
            return
        n = self._n
        x, P = self._x, self._P
        P[:n, :n] /= lam
        r = 1.0 / math.sqrt(lam)
        P[:n, n:] *= r
        P[n:, :n] *= r
        var = np.maximum(np.diag(P)[:n], 1e-12)
        cap = np.sqrt(np.minimum(1.0, PRIOR_SD * PRIOR_SD / var))  # at most the prior's
        P[:n, :] *= cap[:, None]
        P[:, :n] *= cap[None, :]
        if lam < 0.5:
            # (not one flown reversed: its h is watched for it being back, and a change, the
            # tumble it makes when it is, pulled the h that said so back to its verdict's)
            keep = self._flown_reversed()
            kept = x[keep]
            x[:n] = self.baseline + math.sqrt(lam) * (x[:n] - self.baseline)
            x[keep] = kept
            self._publish()

    def _flown_reversed(self) -> list[int]:
        """The thrusters with a reversed verdict: the allocation drives them the other way."""
        return [i for i, v in self.verdicts.items() if v.verdict == REVERSED]

    def _try_again(self, i: int, t_s: float) -> None:
        """A dead thruster's trial (DEAD_RETRY_S): the allocation drives it as healthy, and the
        fit learns it afresh; its verdict stands (and ROV_STATUS says it) until it is found
        pushing (:meth:`_recovered_from`) or weak, or still dead (:meth:`_after_verdict`)."""
        self.trying.add(i)
        self.trials += 1
        self.baseline[i] = self._healthy[i]
        self._suspect[i] = ("", math.nan)
        self._forget(FORGET_TO)
        self._misfit = 0.0
        self._new.append(ThrusterVerdict(i, self.names[i], RETRY, float(self.h[i]), t_s,
                                         news=False))

    def flown_around(self) -> dict[int, ThrusterVerdict]:
        """The verdicts the allocation flies with: all but those of dead ones on trial."""
        return {i: v for i, v in self.verdicts.items() if i not in self.trying}

    def _recovered_from(self, i: int, t_s: float) -> None:
        """A faulty thruster that is driven (a weak or reversed one, a dead one on trial)
        pushes as it did when healthy, for RECOVERED_S: a loose connector that holds again, or
        a fault of the SITL's table that ended. The verdict is dropped, and the fit learns
        afresh."""
        v = self.verdicts.pop(i)
        self._faulty[i] = False
        self.trying.discard(i)
        self._retry_after[i], self._retry_at[i] = DEAD_RETRY_S, math.inf
        self.baseline[i] = self._healthy[i]
        self._suspect[i] = ("", math.nan)
        self._new.append(ThrusterVerdict(i, v.name, OK, float(self.h[i]), t_s))
        self._forget(FORGET_TO)

    def _after_verdict(self, i: int, h: float, t_s: float) -> None:
        """A thruster was judged faulty: the fit learns the others afresh from the data that
        follow. While one fails, the fit blames its partner too for a while (their thrusts
        change together: a dead zf read zr as h = 0.1), and the allocation that then flies
        around the faulty one changes what every other is asked for."""
        if not self._faulty[i]:
            self._healthy[i] = self.baseline[i]  # to judge it against, and to go back to
        if i in self.trying:  # a trial's finding: the next trial waits twice as long
            self.trying.discard(i)
            self._retry_after[i] = min(DEAD_RETRY_MAX_S, 2.0 * self._retry_after[i])
        if self.verdicts[i].verdict == DEAD:
            self._retry_at[i] = t_s + self._retry_after[i]
        self.baseline[i] = h  # the prior of the faulty one: what it was judged to give
        self._faulty[i] = True
        self._forget(FORGET_TO)
        self._misfit = 0.0
        for k in range(self._n):
            if k not in self.verdicts:
                self._suspect[k] = ("", math.nan)

    def states(self) -> tuple[str, ...]:
        """Each thruster's verdict so far, in motor order: OK (nothing wrong seen), WEAK, DEAD
        or REVERSED."""
        return tuple(self.verdicts[i].verdict if i in self.verdicts else OK
                     for i in range(self._n))

    def take_new(self) -> list[ThrusterVerdict]:
        """The verdicts given since the last call, oldest first."""
        new, self._new = self._new, []
        return new


class _Block:
    """The sums of one block's frames."""

    __slots__ = ("est0", "n", "f", "quat", "u", "w", "rates", "utilde")

    def __init__(self, t_s: float, est0, n_motors: int) -> None:
        self.est0 = est0
        self.n = 0
        self.f = np.zeros(3)
        self.quat = np.zeros(4)
        self.u = self.w = 0.0
        self.rates = np.zeros(3)
        self.utilde = np.zeros(n_motors)

    def add(self, volts, acc, est) -> None:
        self.n += 1
        self.f += acc
        self.quat += est.quat_nb
        self.u += est.surge_m_s
        # the heave speed from the depth rate: ḋ = k_x u + k_z w, k NED down (sway left out)
        kx, _, kz = down_in_body_euler(est.roll_rad, est.pitch_rad)
        self.w += (est.depth_rate_m_s - kx * est.surge_m_s) / (kz if abs(kz) > 0.2 else 0.2)
        self.rates += (est.p_rad_s, est.q_rad_s, est.r_rad_s)
        self.utilde += [x * abs(x) for x in volts]


#: N: a change of the heave the thrusters give to hold a depth, this large and lasting
#: TRIM_HOLD_S, is said: the vehicle got lighter or heavier (a lost or added weight, a flooding
#: hull). A 0.3 m/s current or a ±25 % plant moves it by under 2 N.
TRIM_CHANGE_N = 5.0
TRIM_FAST_S = 2.0  #: s: the heave's mean now
TRIM_SLOW_S = 60.0  #: s: and what it was (the reference a change is measured from)
TRIM_HOLD_S = 3.0  #: s a change must hold before it is said
TRIM_STEADY_M_S = 0.05  #: m/s: the heave is only counted while the depth rate is under this
#: s of counted frames after which the reference is kept: before, it follows the heave now (at
#: arming the LQ pushes 11 N, and settles to the 2 N of the ballast within 4 s)
TRIM_WARMUP_S = 4.0


class TrimWatch:
    """The vehicle's trim from the heave its thrusters give while it holds a depth: a lasting
    change (a weight lost, a hull flooding) is said, with the newtons and which way.

    Parameters
    ----------
    vehicle : Vehicle
        The thruster geometry (the heave each motor's u|u| gives).
    """

    def __init__(self, vehicle: Vehicle) -> None:
        self._Z = np.asarray(Dynamics(vehicle).B_u)[2, :].tolist()  # N per V² of each motor
        #: the motors that give heave (whose fault, or trial, the heave held is not the trim's)
        self.heave_motors = frozenset(i for i, z in enumerate(self._Z) if z)
        self.reset()

    def reset(self) -> None:
        """Forget the trim (a new dive)."""
        self.fast = self.slow = math.nan  #: N: the heave's means now and over a minute
        self._since = math.nan
        self._t = math.nan
        self._counted_s = 0.0

    def step(self, t_s: float, volts, depth_rate_m_s: float) -> str | None:
        """One frame: the motors' voltages ``volts`` (V, the vehicle file's sense) and the
        estimated depth rate (m/s) at board time ``t_s`` (s). Returns a line to say, or None.
        """
        dt = t_s - self._t if self._t == self._t else 0.0
        self._t = t_s
        if not (abs(depth_rate_m_s) < TRIM_STEADY_M_S and 0.0 < dt < 1.0):
            self._since = math.nan
            if self._counted_s < TRIM_WARMUP_S:  # the warm-up is one steady stretch (a
                self.fast = self.slow = math.nan  # sample caught between the surges of a
                self._counted_s = 0.0             # tumble set the reference 60 N off)
            return None
        z = sum(c * u * abs(u) for c, u in zip(self._Z, volts, strict=True))  # +: down
        if self.fast != self.fast:
            self.fast = self.slow = z
            return None
        self.fast += (1.0 - math.exp(-dt / TRIM_FAST_S)) * (z - self.fast)
        self._counted_s += dt
        if self._counted_s < TRIM_WARMUP_S:
            self.slow = self.fast
            return None
        change = self.fast - self.slow
        if abs(change) < TRIM_CHANGE_N:
            self._since = math.nan
            self.slow += (1.0 - math.exp(-dt / TRIM_SLOW_S)) * (z - self.slow)
            return None
        if self._since != self._since:
            self._since = t_s
        if t_s - self._since < TRIM_HOLD_S:
            return None
        self.slow, self._since = self.fast, math.nan  # said once: the new trim is the reference
        # pushing down harder to hold the depth: the vehicle is lighter
        way = "lighter" if change > 0 else "heavier: flooding?"
        return f"Trim changed: {abs(change):.0f} N {way}"
