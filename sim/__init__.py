"""The simulated field: object-target chassis, a VUT with its own driver model, and the links.

Real time over MQTT (``sim.field.run``) and lockstep on a simulated clock (``sim.lockstep``)
step the same ``SimField``.
"""
