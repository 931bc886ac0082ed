"""The simulated field's error types."""


class CommandRejected(Exception):
    """A command that does not fit the participant's mode or pose; ``str(exc)`` goes into the
    ack's detail, so say what is wrong and what to do."""
