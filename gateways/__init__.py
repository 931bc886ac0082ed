"""The real participants' side of the wire: gateways that turn a device's output (a Racelogic
VBOX, any GNSS receiver's NMEA, an OxTS INS's NCOM) into protocol-v1 states in a site's map
frame.  Field side, like ``sim/``: they talk to the cloud only through the broker."""
