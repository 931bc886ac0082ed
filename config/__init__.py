"""What the processes are told by their environment (``TM_*``, ``DATABASE_URL``, ``MQTT_URL``).

The lowest layer of the application, next to ``solver/``: any package may import it, and it
imports none of them.
"""
