"""ROS 2 bags as ``ros2 bag record`` writes them: rosbag2 folders with ``metadata.yaml``, in
MCAP or sqlite3 storage, split into several files or not, and zip archives of such folders.

Modules: :mod:`~ident.ingest.rosbag2.metadata` (the folder and the files ``metadata.yaml``
lists), :mod:`~ident.ingest.rosbag2.db3` (sqlite3 storage through ``rosbags``),
:mod:`~ident.ingest.rosbag2.archive` (safe extraction of a zip) and
:mod:`~ident.ingest.rosbag2.bag` (any bag as one scanner, and the readers).

>>> from ident.ingest.rosbag2 import read_bag   # doctest: +SKIP
>>> log = read_bag("rosbag2_2024_05_01-10_00_00")   # a folder ROS 2 wrote  # doctest: +SKIP
"""

from ident.ingest.rosbag2.archive import extract_bag
from ident.ingest.rosbag2.bag import BAG_SUFFIXES, is_bag, open_bag, read_bag, read_bag_streams
from ident.ingest.rosbag2.metadata import STORAGES, BagFolder, bag_folder

__all__ = [
    "BAG_SUFFIXES",
    "STORAGES",
    "BagFolder",
    "bag_folder",
    "extract_bag",
    "is_bag",
    "open_bag",
    "read_bag",
    "read_bag_streams",
]
