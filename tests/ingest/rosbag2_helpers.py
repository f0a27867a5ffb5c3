"""rosbag2 bags written by ``rosbags`` (single, split, MCAP or sqlite3) from the messages of
the bundled log, and zip archives of them or of hostile members, for the tests of the rosbag2
readers and of the service's zip uploads."""

from __future__ import annotations

import io
import shutil
import zipfile
from pathlib import Path

import numpy as np

from ident.robot import datasets_dir
from tests.ingest.ingest_helpers import reference_decode

BUNDLED = datasets_dir() / "logs" / "planar3_excitation.mcap"
TOPICS = ("/joint_states", "/base_wrench")


def bundled_messages():
    """The bundled log's messages in log-time order: (log_time, topic, decoded message)."""
    decoded = reference_decode(BUNDLED)
    events = [(log, topic, msg) for topic in TOPICS for _, log, msg in decoded[topic]]
    return sorted(events, key=lambda e: (e[0], TOPICS.index(e[1])))


def write_bag(path: Path, events, storage: str) -> Path:
    """A rosbag2 bag written by rosbags, messages serialized by its typestore."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    t = ts.types
    joint_state, wrench_stamped = (
        t["sensor_msgs/msg/JointState"],
        t["geometry_msgs/msg/WrenchStamped"],
    )
    header, stamp = t["std_msgs/msg/Header"], t["builtin_interfaces/msg/Time"]
    wrench, vector = t["geometry_msgs/msg/Wrench"], t["geometry_msgs/msg/Vector3"]
    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    with Writer(path, version=9 if storage == "mcap" else 8, storage_plugin=plugin) as writer:
        conns = {
            "/joint_states": writer.add_connection(
                "/joint_states", joint_state.__msgtype__, typestore=ts
            ),
            "/base_wrench": writer.add_connection(
                "/base_wrench", wrench_stamped.__msgtype__, typestore=ts
            ),
        }
        for log_time, topic, m in events:
            h = header(
                stamp=stamp(sec=m.header.stamp.sec, nanosec=m.header.stamp.nanosec),
                frame_id=m.header.frame_id,
            )
            if topic == "/joint_states":
                msg = joint_state(
                    header=h,
                    name=list(m.name),
                    position=np.array(m.position, float),
                    velocity=np.array(m.velocity, float),
                    effort=np.array(m.effort, float),
                )
            else:
                f, q = m.wrench.force, m.wrench.torque
                msg = wrench_stamped(
                    header=h,
                    wrench=wrench(
                        force=vector(x=f.x, y=f.y, z=f.z), torque=vector(x=q.x, y=q.y, z=q.z)
                    ),
                )
            writer.write(conns[topic], log_time, ts.serialize_cdr(msg, msg.__msgtype__))
    return path


def split_bag(folder: Path, events, storage: str, parts: int = 3) -> Path:
    """A split bag as ``ros2 bag record --max-bag-size`` leaves it: the files of ``parts``
    consecutive time ranges in one folder, all listed (in order) by one metadata.yaml."""
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe")
    cuts = np.linspace(0, len(events), parts + 1).astype(int)
    folder.mkdir()
    merged = None
    for i in range(parts):
        part = write_bag(
            folder.parent / f"{folder.name}-part{i}", events[cuts[i] : cuts[i + 1]], storage
        )
        info = yaml.load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        (file,) = [part / name for name in info["relative_file_paths"]]
        name = f"{folder.name}_{i}{file.suffix}"
        shutil.move(file, folder / name)
        if merged is None:
            merged = info | {"relative_file_paths": [], "files": [], "message_count": 0}
            counts = {x["topic_metadata"]["name"]: x for x in merged["topics_with_message_count"]}
            for x in counts.values():
                x["message_count"] = 0
        merged["relative_file_paths"].append(name)
        for entry in info.get("files", []):
            merged["files"].append(entry | {"path": name})
        merged["message_count"] += info["message_count"]
        for x in info["topics_with_message_count"]:
            counts[x["topic_metadata"]["name"]]["message_count"] += x["message_count"]
        shutil.rmtree(part)
    with open(folder / "metadata.yaml", "w") as fh:
        YAML().dump({"rosbag2_bagfile_information": merged}, fh)
    return folder


def zip_members(members: dict[str, bytes], mode: int | None = None) -> bytes:
    """A zip archive (deflated) of ``members`` (name -> bytes), each with Unix ``mode`` bits
    when given (``0o120777``: a symbolic link whose target is the member's bytes)."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            info = zipfile.ZipInfo(name)
            info.compress_type = zipfile.ZIP_DEFLATED
            if mode is not None:
                info.external_attr = mode << 16
            zf.writestr(info, data)
    return out.getvalue()


def zip_folder(folder: Path, prefix: str) -> bytes:
    """A zip archive of the files of ``folder``, as ``prefix/<name>``."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zf:
        for file in sorted(folder.iterdir()):
            zf.write(file, f"{prefix}/{file.name}")
    return out.getvalue()


def zip_of_zeros(n_bytes: int, level: int | None = None) -> bytes:
    """A zip bomb: one member ``bag/bag_0.mcap`` of ``n_bytes`` zero bytes (a multiple of 1 MiB),
    deflated at ``level`` (default zlib's; level 1 is twice as fast, a quarter as small)."""
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=level) as zf:
        with zf.open("bag/bag_0.mcap", "w") as member:
            block = bytes(1 << 20)
            for _ in range(n_bytes // len(block)):
                member.write(block)
    return out.getvalue()
