"""Troublemaker: a cloud-control test command centre for automated driving systems."""

__version__ = "0.1.0"
