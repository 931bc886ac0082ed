"""The wire: topics, the message codec and the MQTT link (docs/protocol.md)."""
