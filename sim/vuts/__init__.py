"""The VUT zoo: driver models that differ in kind from ``sim.generic_driver`` (and from each
other), to test the planner against VUTs it was not built around (docs/vut-models.md, "The
zoo").  Each is written the way a model outside the project is: against the plug-in interface
of ``sim.vut`` only (tests/test_layers.py checks that), and each is a ``--vut`` value by its
name here.
"""

ZOO: dict[str, str] = {
    "late-reactor": "sim.vuts.late_reactor:LateReactor",
    "idm-gap": "sim.vuts.idm_gap:IdmGapAcceptor",
    "stop-and-creep": "sim.vuts.stop_and_creep:StopAndCreep",
    "never-yields": "sim.vuts.never_yields:NeverYields",
    "headway-keeper": "sim.vuts.headway_keeper:HeadwayKeeper",
    "own-speed": "sim.vuts.own_speed:OwnSpeedDriver",
}
"""``--vut`` name -> ``module:Class``."""
