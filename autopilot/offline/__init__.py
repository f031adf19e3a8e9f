"""The log tools that need the frame stepper or the whole stack.

- :mod:`autopilot.offline.reestimate` — ``rov reestimate``: the estimator re-run over a tlog's
  board frames, as the node ran it;
- :mod:`autopilot.offline.sysid` — ``rov sysid``, the command; :mod:`autopilot.offline.sysid_log`
  reads its logs through the frame stepper, :mod:`autopilot.offline.excitation` flies the SITL
  to make them; the regressors, the fit and the vehicle-file output are in
  :mod:`logtools.sysid`;
- :mod:`autopilot.offline.commands` — registers them with ``rov``.

The log tools that need no estimator (replay, report) are in :mod:`logtools`.
"""
