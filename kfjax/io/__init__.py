"""Logs in and out: the :class:`~kfjax.io.data.ImuLog` container and its segments and truth
(``data``), the one validated loading path (``load``), the checks every log passes (``validate``),
kfjax's native MCAP format (``mcap``) and the strict pass over an MCAP file's records
(``mcap_scan``), ROS 2 ``sensor_msgs/msg/Imu`` MCAP (``ros2``), CSV / NumPy / PSINS importers
(``importers``) and exporters (``exporters``), the body-frame conversions (``frames``), imucal's
sessions (``imucal``), atomic file writing (``files``) and the size-bounded reading of a JSON
object embedded in a file (``json_record``).

May import: ``kfjax.core``; ``load`` also resolves the name of a shipped data set through
``kfjax.datasets`` (a known back-edge, inside the function that needs it).
"""
