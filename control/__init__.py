"""The controllers: pure Python on SI values, no MAVLink (they run onboard, offline and in the
benchmarks alike).  Each reads the one estimate type, :class:`rovcore.state.Estimate`.

- :mod:`control.types` — the operator's sticks (:class:`~control.types.Pilot`), the references
  (:class:`~control.types.References`, with their limits) and a controller's
  :class:`~control.types.Output`
- :mod:`control.config` — the controllers' tuning, one immutable config each, read from the
  parameter registry once per change (the controllers themselves never read it)
- :mod:`control.allocation` — generalized force τ → motor voltages → driver codes
- :mod:`control.manual` — MANUAL: per-motor commands or the sticks through the allocation
- :mod:`control.pid` — a PID with anti-windup
- :mod:`control.decentralized` — the original design's decentralized PID controller
- :mod:`control.lq` — LQ control on exact linearization of Fossen's model
- :mod:`control.surface` — the emergency surfacing behaviour
"""
