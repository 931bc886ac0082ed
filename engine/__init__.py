"""The run and campaign engine, between the pure core (``solver/``, ``sim/``) and the services
(``backend/``): the cloud loop a worker drives (``cloudloop``), the same loop in lockstep with a
simulated field (``lockstep``), a campaign of such runs (``runner``) and its report (``report``).

No I/O of its own beyond the link it is given and the files it is asked to write.
"""
