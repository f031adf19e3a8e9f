"""The link: MAVLink between the board, the node and the ground stations.  It builds on
:mod:`rovcore` alone (the layers are in docs/architecture.md, checked by import-linter).

- :mod:`rovlink.protocol` — the MAVLink dialect (``dialect/rov.xml``), its generated bindings,
  the motor layout, and the mode and failsafe names
- :mod:`rovlink.links` — serial, UDP and in-memory transports
- :mod:`rovlink.endpoint` — MAVLink framing over a transport, with counters and tlog;
  :mod:`rovlink.signing` — MAVLink 2 signing of the station link (the key file)
- :mod:`rovlink.fastcodec` — pymavlink-exact packing and parsing, generated from its metadata
- :mod:`rovlink.tlog` — tlog writing and reading
- :mod:`rovlink.param_server` — the PARAM protocol on :class:`rovcore.params.ParamRegistry`
- :mod:`rovlink.sim_faults` — the simulator's fault table, shared by the SITL and the station
- :mod:`rovlink.commands` — ``rov params`` and ``rov mavgen``
"""
