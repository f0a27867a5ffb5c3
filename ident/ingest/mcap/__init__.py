"""ROS 2 bags in MCAP: ``sensor_msgs/msg/JointState`` and ``geometry_msgs/msg/WrenchStamped``.

Modules: :mod:`~ident.ingest.mcap.records` (the MCAP record layer, streamed chunk by chunk),
:mod:`~ident.ingest.mcap.cdr` (numba kernels that decode and encode little-endian CDR),
:mod:`~ident.ingest.mcap.streams` (per-topic collectors), :mod:`~ident.ingest.mcap.ros_types`
(message type names and definitions), :mod:`~ident.ingest.mcap.read` and
:mod:`~ident.ingest.mcap.write`; :mod:`~ident.ingest.mcap.merged` reads the files of a split
bag as one.
"""

from ident.ingest.mcap.read import read_mcap, read_mcap_streams
from ident.ingest.mcap.write import write_mcap, write_mcap_streams

__all__ = ["read_mcap", "read_mcap_streams", "write_mcap", "write_mcap_streams"]
