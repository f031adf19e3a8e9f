"""The ground station's widgets, one module per kind.

- :mod:`gcs.widgets.hud` — attitude indicator and depth gauge (QPainter)
- :mod:`gcs.widgets.sonar` — the SONAR ranges around the vehicle (QPainter)
- :mod:`gcs.widgets.plots` — live pyqtgraph plots with a selectable time window
- :mod:`gcs.widgets.numbers` — the numbers and link quality
- :mod:`gcs.widgets.controls` — arm, modes, EMERGENCY, references, motor sliders, lamps, relays
- :mod:`gcs.widgets.params` — the parameter editor
- :mod:`gcs.widgets.statuslog` — the status log
- :mod:`gcs.widgets.alarms` — the alarm banner
- :mod:`gcs.widgets.video` — the video pane with its HUD, the video sources, the pilot view

Every view is given a :class:`gcs.vehicle.VehicleState` and redraws from it when told to; none
of them reads the network.
"""
