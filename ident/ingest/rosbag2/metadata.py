"""A rosbag2 folder as ROS 2 writes it: ``metadata.yaml`` and the storage files it lists.

``ros2 bag record`` writes a folder holding ``metadata.yaml`` (key
``rosbag2_bagfile_information``: ``storage_identifier`` ``mcap`` or ``sqlite3``,
``relative_file_paths``, one per split file, in time order, topics and counts) and the storage
files. :func:`bag_folder` reads that file (safe YAML, size-checked) and checks that every
listed file is a regular file in the folder (names are taken without their directories, as
ROS 2 and rosbags do, so a name cannot point outside the folder). A folder without
``metadata.yaml`` is read when it holds exactly one ``.mcap`` or one ``.db3`` file.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any

from ident.errors import LogError
from ident.ingest.files import quote, read_capped, regular_file
from ident.limits import ReadLimits, limits_or_default

STORAGES: tuple[str, ...] = ("mcap", "sqlite3")
"""The rosbag2 storage plugins read here."""
MAX_METADATA_BYTES = 16 << 20
"""Largest ``metadata.yaml`` read (a bag of 1000 split files lists about 1 MiB)."""
_SUFFIX = {"mcap": ".mcap", "sqlite3": ".db3"}


@dataclass(frozen=True)
class BagFolder:
    """A rosbag2 bag on disk.

    Attributes
    ----------
    path : Path
        The folder (or, for a bare ``.db3`` file, the file).
    storage : {"mcap", "sqlite3"}
    files : tuple of Path
        The storage files, in the order of ``relative_file_paths`` (time order).
    has_metadata : bool
        Whether the bag came with a ``metadata.yaml``.
    """

    path: Path
    storage: str
    files: tuple[Path, ...]
    has_metadata: bool


def _load_yaml(path: Path) -> Any:
    """The document of a ``metadata.yaml``, refusing aliases before it is built.

    rosbag2 writes no anchors or aliases; a few kB of nested aliases describe a tree of
    billions of nodes that any walk of it (a message quoting a value, a summary) would expand,
    so an alias is refused while the file is scanned (its events, linear in its bytes), before
    the document exists.
    """
    from ruamel.yaml import YAML, YAMLError
    from ruamel.yaml.events import AliasEvent

    data = read_capped(
        path, MAX_METADATA_BYTES, what="metadata.yaml", limit_name="16 MiB for metadata.yaml"
    )
    yaml = YAML(typ="safe")
    try:
        text = data.decode("utf-8")
        alias = next((e for e in yaml.parse(text) if isinstance(e, AliasEvent)), None)
        document = None if alias is not None else yaml.load(text)
    except (YAMLError, UnicodeDecodeError, ValueError) as exc:
        raise LogError(f"{path}: not a readable metadata.yaml ({str(exc)[:200]})") from None
    if alias is not None:
        raise LogError(
            f"{path}: metadata.yaml uses a YAML alias (*{str(alias.anchor)[:50]}); rosbag2 "
            "writes none, and aliases can describe a document too large to read"
        )
    return document


def _info(folder: Path, document: Any) -> dict[str, Any]:
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise LogError(
            f"{folder}/metadata.yaml: no 'rosbag2_bagfile_information' mapping; not the "
            "metadata of a rosbag2 bag"
        )
    return info


def _storage(folder: Path, info: dict[str, Any]) -> str:
    storage = info.get("storage_identifier")
    if storage not in STORAGES:
        raise LogError(
            f"{folder}/metadata.yaml: storage_identifier {quote(str(storage))} is not read; "
            f"expected one of {STORAGES}"
        )
    mode = str(info.get("compression_mode") or "").lower()
    if mode not in ("", "none"):
        raise LogError(
            f"{folder}: the bag is compressed (compression_mode {quote(mode)}, format "
            f"{quote(str(info.get('compression_format') or ''))}); decompress it first "
            "(ros2 bag decompress), or record with MCAP's own chunk compression"
        )
    return storage


def _listed_files(folder: Path, info: dict[str, Any], storage: str, limits: ReadLimits):
    names = info.get("relative_file_paths")
    if not isinstance(names, list) or not names:
        raise LogError(f"{folder}/metadata.yaml: relative_file_paths lists no storage files")
    if len(names) > limits.max_bag_files:
        raise LogError(
            f"{folder}/metadata.yaml lists {len(names)} storage files, more than the limit of "
            f"{limits.max_bag_files} (max_bag_files)"
        )
    files = []
    for name in names:
        if not isinstance(name, str) or not name or "\x00" in name:
            raise LogError(f"{folder}/metadata.yaml: a storage file name {quote(str(name))}")
        # the name only, as ROS 2 and rosbags read it: never a path out of the folder
        base = PureWindowsPath(PurePosixPath(name).name).name
        if base in ("", ".", ".."):
            raise LogError(f"{folder}/metadata.yaml: a storage file name {quote(name)}")
        path = folder / base
        if not path.exists() and storage == "sqlite3" and not base.endswith(".db3"):
            path = folder / f"{base}.db3"  # early sqlite3 bags list names without the suffix
        files.append(regular_file(path, f"{storage} storage file listed in metadata.yaml")[0])
    if len(set(files)) != len(files):
        raise LogError(f"{folder}/metadata.yaml lists a storage file twice")
    return tuple(files)


def bag_folder(path: str | os.PathLike, limits: ReadLimits | None = None) -> BagFolder:
    """The storage and files of a rosbag2 folder.

    Parameters
    ----------
    path : path-like
        A folder with a ``metadata.yaml``, or with exactly one ``.mcap`` or ``.db3`` file.
    limits : ReadLimits, optional
        ``max_bag_files`` (default :data:`~ident.limits.DEFAULT_LIMITS`).

    Raises
    ------
    LogError
        If the metadata does not parse, names another storage, a compressed bag, or files
        that are missing or not regular files, or the folder is no bag.
    """
    limits = limits_or_default(limits)
    folder = Path(path)
    meta = folder / "metadata.yaml"
    if meta.exists():
        info = _info(folder, _load_yaml(meta))
        storage = _storage(folder, info)
        return BagFolder(folder, storage, _listed_files(folder, info, storage, limits), True)
    found = {kind: sorted(folder.glob(f"*{suffix}")) for kind, suffix in _SUFFIX.items()}
    candidates = [(kind, files[0]) for kind, files in found.items() if len(files) == 1]
    if len(candidates) == 1 and sum(len(f) for f in found.values()) == 1:
        kind, file = candidates[0]
        return BagFolder(folder, kind, (regular_file(file, f"{kind} file")[0],), False)
    shown = {kind: [f.name for f in files][:10] for kind, files in found.items()}
    raise LogError(
        f"{folder}: not a rosbag2 folder: no metadata.yaml, and not exactly one .mcap or .db3 "
        f"file (found {shown}); a split bag needs the metadata.yaml ROS 2 wrote with it"
    )
