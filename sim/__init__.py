"""The simulated test field: object-target chassis, a VUT with its own driver model, and links.

Real time over MQTT (``sim.field.run``) and lockstep on a simulated clock (``sim.lockstep``)
step the same ``SimField``.  Modules:

- ``vehicle``: kinematic bicycle with actuator lags and limits (the plant of every vehicle);
- ``participant``: the mode machine and commands all participants share;
- ``chassis``: the object target, tracking the cloud's trajectories under a watchdog;
- ``vut``, ``generic_driver``: the VUT, its driver-model interface and the built-in driver;
- ``reset``, ``world``: driving back to the start pose, one at a time through conflict areas;
- ``transport``: the ``Link`` interface, the in-memory bus, latency and loss injection;
- ``field``, ``lockstep``: the field and its two clocks.
"""
