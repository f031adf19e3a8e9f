"""System identification: Fossen-model coefficients fitted to logged motion by least squares.

The modules, in the order the data flow through them:

- :mod:`logtools.sysid.regressors` — the parameter vector theta, :class:`LogData` (what
  one tlog gives: the motor state u~ and the ROV_STATEs), the columns of the equation
  (:func:`regressors`) and their filtering into :class:`Samples` (:func:`prepare`);
- :mod:`logtools.sysid.fit` — the bounded, weighted least squares, its statistics
  (:class:`SysidResult`) and their summary;
- :mod:`logtools.sysid.vehicle_file` — the prior vehicle file rewritten with the fit.

What needs the estimator is in :mod:`autopilot.offline`: reading a tlog into a
:class:`LogData` (:mod:`autopilot.offline.sysid_log`, which steps the frame stepper), the
excitation flights in the SITL (:mod:`autopilot.offline.excitation`) and the command
``rov sysid`` (:mod:`autopilot.offline.sysid`).

The equation
------------
Fossen's model (:mod:`rovcore.model`; docs/vehicle.md, "5. Equations of motion") is, row by
row for the six DOF,

    M_RB nu_dot + C_RB(nu) nu + g(eta) = tau(u) - M_A nu_dot - C_A(nu) nu - D(nu) nu.

The left-hand side holds what is known without a water test: the rigid-body mass and inertia
(weighed and taken from CAD), weight and buoyancy and the centre of buoyancy, so ``M_RB``,
``C_RB`` and ``g`` are computed from the vehicle file and the measured motion. The right-hand
side is **linear in the unknown coefficients** theta:

- added mass X_udot ... N_rdot (in ``M_A nu_dot`` and, cross-coupled, in ``C_A(nu) nu``,
  whose rows hold the Munk moments);
- linear and quadratic damping X_u ... N_r and X_uu ... N_rr (``D`` is diagonal: the motions
  are taken as decoupled);
- each thruster's C in F = C u|u| and the main thruster's roll reaction torque C_Mt
  (``tau = B_u u~``, :func:`rovcore.model.thruster_matrix`).

So every sample gives six rows of ``y = Phi theta`` and the fit is one bounded linear least
squares problem (:func:`scipy.optimize.lsq_linear`, with Fossen's signs as bounds: added
mass and damping <= 0, C > 0), solved with each DOF's rows weighted by the inverse of its
residual RMS (two passes), so a DOF measured in N m does not drown one in N.

Inputs: thrust from the motor codes
-----------------------------------
The log holds the codes (0-255) of ROV_MOTOR_COMMAND, not the thrust. The motor state is what
the node's frame stepper (:class:`autopilot.frame.FrameStepper`) makes of them, frame by board
frame, so sysid, the onboard estimator and ``rov reestimate`` share one set of rules: code ->
voltage with the driver's dead band (:func:`rovcore.model.code_to_volts`) at the bus voltage
the board measured in the frame before (ROV_BOARD_ANALOG; 5 % of bus voltage is 10 % of
thrust), a stop where the motor's relay is off, then the first-order motor lag
``vehicle.time_constant`` over the board's frame interval (:class:`rovcore.model.Motors`, as in
the plant, :mod:`sitl.plant`), then u~ = u|u|. :class:`LogData` carries u~ at the tlog stamps
of the board frames; :func:`prepare` interpolates it onto the motion's samples.

Accelerations: the same filter on both sides
--------------------------------------------
nu_dot is not logged, and differentiating measured velocities amplifies their noise. So the
whole equation is low-pass filtered with one kernel h, a Hann window of ``--window`` seconds:
every column (products like q w and |u|u, the thrust, g) is replaced by h * column, and the
acceleration terms by h * nu_dot = h' * nu, which is exact (integrate by parts; h is zero at
both ends), so no data are differentiated and no column leads or lags another. (This is the
"modulating function" form of equation-error identification.) The Savitzky-Golay filter
(``--filter savgol``) is kept for comparison: its derivative is not the derivative of its
smoothing, and at a 0.2 s window that mismatch alone biases the fitted coefficients by tens
of percent (``bench/sysid_accuracy.py``).

What can be identified from which motion (``--motion``)
-------------------------------------------------------
One DOF alone, (M_RB - a) nu_dot = d_l nu + d_q |nu| nu + C u~, only fixes ratios: scale a,
d_l, d_q and C suitably and it still holds. What pins the absolute values are terms whose
coefficient is known: the restoring moment B z_b sin(theta) in pitch and roll, and the
rigid-body coupling C_RB(nu) nu (m omega x v) that ties the rows together.

- ``truth`` (SITL logs: ROV_STATE source TRUTH, every frame; on a real vehicle, a DVL and a
  gyro would play this part): nu = (u, v, w, p, q, r) is known and all six rows are used. With
  every DOF excited at once the couplings pin the scale, and the fit gives the added mass and
  damping of surge, sway, heave, pitch and yaw, the roll damping K_p, every thruster's C and
  C_Mt. Surge added mass is the hardest (X_udot is 3 % of the surge inertia).
- ``estimate`` (any log: the onboard estimator's ROV_STATE at SR_ATTITUDE_HZ): it has the
  attitude, the rates p, q, r, depth and depth rate, but **no surge or sway speed** (no speed
  sensor). Only the heave, pitch and yaw rows are used, and only their added mass and damping
  (Z_wdot, Z_w, Z_ww, M_qdot, M_q, M_qq, N_rdot, N_r, N_rr) are fitted: without the couplings
  yaw has nothing that fixes the scale, so the thrust coefficients C must be known, from a
  bollard-pull test or a truth/DVL fit, and are taken from the vehicle file. u and v, which
  the heave row (d_dot = R_nb row 3 . (u, v, w)) and the Munk moments need, are integrated from
  the prior model's surge and sway rows; keep them small: fly these logs with the main
  thruster stopped, no sway force, heave, pitch and yaw one at a time
  (:func:`autopilot.offline.excitation.make_excitation_log` with ``motion="estimate"``). The
  estimator's depth rate lags the motion by about 20 ms and is noisy, so heave's linear
  damping Z_w is the least certain number of this mode.
- In both modes a coefficient that the vehicle file sets to exactly 0 (K_pdot and K_pp of a
  body of revolution) is held at 0, a coefficient the logs do not excite (C_Mt with the main
  thruster stopped) keeps its value, and ``--hold`` holds more.

Honest limits: the rigid-body terms, g and the motor lag are taken as known and exact; the
standard errors assume the residuals are what the model cannot explain (they are inflated for
the residuals' correlation, but they do not cover a wrong model structure, so they are
smaller than the errors ``bench/sysid_accuracy.py`` measures); the dead band and the
code-to-voltage map are the vehicle file's. The bus voltage is the highest pack, as the node
takes it (the packs feed the bus through diodes); the highest of six noisy readings of equal
packs is biased high by about one ADC count (0.1 % of the voltage, 0.2 % of the thrust), which
ends up in the fitted thrust coefficients C. Samples near the surface (depth < one hull
diameter, where buoyancy changes) and the first ``--skip`` seconds of each log are not used.
"""
