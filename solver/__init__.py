"""The pure core: geometry, safety measures, the game and motion planning.

Nothing in this package does I/O, reads a clock or keeps global state: time is an argument,
numpy arrays and frozen dataclasses go in and come out.
"""
