"""Studies over F and the filter: Table 3 and held-out evaluations (``study``), batched sweeps of F
(``sweep``) and how they run (``execution``), across processes (``distributed``, with its
self-check ``distributed_check``), the KF Monte-Carlo (``montecarlo``) and the moving-vehicle
field study (``field_study``).

May import: everything below it (``core`` to ``optimise``), never the CLI.
"""
