"""What the data say about themselves: the Allan deviation family and the noise-term fit on plain
arrays (``allan``), an IMU log's noise terms in human units, its report and plot (``imu_noise``),
static stretches found in a log (``static_detect``) and the inspection report (``inspect``).

May import: ``kfjax.core``, ``kfjax.io``.
"""
