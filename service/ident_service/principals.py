"""API keys and the principals they name.

A service may have several keys: the single ``IDENT_API_KEY`` (an admin key named
``default``), the entries of a keys file (``IDENT_API_KEYS_FILE``, YAML or JSON: a list of
``{name, key, admin}``) and the ``name:key`` pairs of ``IDENT_API_KEYS`` (not admins). A key
may be given in clear or as the SHA-256 hex digest of its bytes, ``sha256:<64 hex digits>``, so
the file need not hold secrets. Every request's key is compared in constant time against the
digests of all keys (:meth:`KeyRing.identify`).

Examples
--------
>>> ring = KeyRing.build(file_entries=[{"name": "alice", "key": "a-secret-key"}])
>>> ring.identify(b"a-secret-key")
Principal(name='alice', admin=False)
>>> ring.identify(b"wrong") is None
True
"""

from __future__ import annotations

import hashlib
import hmac
import json
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.@-]{0,63}$"
DIGEST_PREFIX = "sha256:"
DEFAULT_NAME = "default"
"""The name of the principal of ``IDENT_API_KEY``."""
MIN_KEY_CHARS = 8
ENTRY_FIELDS = frozenset({"name", "key", "admin"})


class KeysError(ValueError):
    """A keys file or ``IDENT_API_KEYS`` that does not describe keys; the message says where."""


@dataclass(frozen=True)
class Principal:
    """Who a request's key names.

    Attributes
    ----------
    name : str
        The key's name: the owner recorded on what its requests create.
    admin : bool
        Whether it sees and acts on every owner's resources.
    """

    name: str
    admin: bool = False


PUBLIC = Principal(name="", admin=False)
"""The principal of a request to a public path of a keyed service: owns and sees nothing."""


@dataclass(frozen=True)
class KeyEntry:
    """One key: its principal and the SHA-256 digest of its bytes."""

    principal: Principal
    digest: bytes


def digest_of(key: bytes) -> bytes:
    """The SHA-256 digest of a key's bytes."""
    return hashlib.sha256(key).digest()


def parse_key(text: str, where: str) -> bytes:
    """The digest of a key given in clear or as ``sha256:<hex>``.

    Raises
    ------
    KeysError
        On an empty or short key, or a malformed digest.
    """
    if text.startswith(DIGEST_PREFIX):
        hexdigest = text[len(DIGEST_PREFIX) :].strip().lower()
        if not re.fullmatch(r"[0-9a-f]{64}", hexdigest):
            raise KeysError(f"{where}: a digest key is sha256: and 64 hex digits")
        return bytes.fromhex(hexdigest)
    if len(text) < MIN_KEY_CHARS:
        raise KeysError(f"{where}: the key is shorter than {MIN_KEY_CHARS} characters")
    if text != text.strip() or any(ord(c) < 0x21 or ord(c) > 0x7E for c in text):
        raise KeysError(f"{where}: a key is printable ASCII without spaces")
    return digest_of(text.encode())


def entry(name: Any, key: Any, admin: Any, where: str) -> KeyEntry:
    """A checked :class:`KeyEntry`; :class:`KeysError` naming ``where`` otherwise."""
    if not isinstance(name, str) or not re.match(NAME_PATTERN, name):
        raise KeysError(
            f"{where}: name must be 1-64 letters, digits or _.@- (starting with a letter or "
            f"digit), got {name!r}"
        )
    if not isinstance(key, str):
        raise KeysError(f"{where} ({name}): key must be a string")
    if not isinstance(admin, bool):
        raise KeysError(f"{where} ({name}): admin must be true or false, got {admin!r}")
    return KeyEntry(Principal(name, admin), parse_key(key, f"{where} ({name})"))


def entries_of_document(data: Any, where: str) -> list[KeyEntry]:
    """The entries of a keys file's content: a list of ``{name, key, admin}`` mappings
    (``admin`` optional, default false)."""
    if isinstance(data, dict) and set(data) == {"keys"}:
        data = data["keys"]
    if not isinstance(data, list) or not data:
        raise KeysError(f"{where}: expected a non-empty list of {{name, key, admin}} entries")
    found = []
    for i, item in enumerate(data, start=1):
        at = f"{where}: entry {i}"
        if not isinstance(item, dict):
            kind = type(item).__name__
            raise KeysError(f"{at}: expected a mapping with name and key, got {kind}")
        unknown = sorted(set(map(str, item)) - ENTRY_FIELDS)
        if unknown:
            raise KeysError(f"{at}: unknown fields {unknown}; an entry has name, key, admin")
        missing = [f for f in ("name", "key") if f not in item]
        if missing:
            raise KeysError(f"{at}: missing {', '.join(missing)}")
        found.append(entry(item["name"], item["key"], item.get("admin", False), at))
    try:
        check_unique(found)
    except KeysError as exc:
        raise KeysError(f"{where}: {exc}") from None
    return found


def read_keys_file(path: Path) -> list[KeyEntry]:
    """The entries of a keys file: JSON for a ``.json`` file, else YAML (JSON included).

    Raises
    ------
    KeysError
        If the file cannot be read or does not describe keys.
    """
    where = f"keys file {path}"
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise KeysError(f"{where}: cannot be read: {exc.strerror or exc}") from None
    try:
        if Path(path).suffix.lower() == ".json":
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except Exception as exc:  # json.JSONDecodeError, yaml.YAMLError
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise KeysError(f"{where}: not valid YAML or JSON: {first}") from None
    return entries_of_document(data, where)


def parse_keys_env(text: str) -> list[KeyEntry]:
    """The entries of ``IDENT_API_KEYS``: comma-separated ``name:key`` pairs (not admins; a
    key may be ``sha256:<hex>``)."""
    found = []
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise KeysError("IDENT_API_KEYS: expected comma-separated name:key pairs")
    for i, part in enumerate(parts, start=1):
        name, sep, key = part.partition(":")
        if not sep:
            raise KeysError(f"IDENT_API_KEYS: pair {i} is not name:key")
        found.append(entry(name, key, False, f"IDENT_API_KEYS: pair {i}"))
    return found


def check_unique(entries: Iterable[KeyEntry]) -> None:
    """:class:`KeysError` if two keys have the same name or the same key."""
    names: set[str] = set()
    digests: dict[bytes, str] = {}
    for item in entries:
        name = item.principal.name
        if name in names:
            raise KeysError(f"the key name {name!r} is given twice; every key has its own name")
        if item.digest in digests:
            raise KeysError(
                f"the keys {digests[item.digest]!r} and {name!r} are the same key; every "
                "principal has its own key"
            )
        names.add(name)
        digests[item.digest] = name


@dataclass(frozen=True)
class KeyRing:
    """The keys of a service, and who each names."""

    entries: tuple[KeyEntry, ...]

    @classmethod
    def build(
        cls,
        single: str | None = None,
        file_entries: Iterable[KeyEntry | dict] = (),
        env_entries: Iterable[KeyEntry] = (),
    ) -> KeyRing:
        """The ring of ``IDENT_API_KEY`` (admin ``default``), a keys file and
        ``IDENT_API_KEYS``; :class:`KeysError` on duplicate names or keys."""
        items: list[KeyEntry] = []
        if single is not None:
            items.append(KeyEntry(Principal(DEFAULT_NAME, admin=True), digest_of(single.encode())))
        for i, item in enumerate(file_entries, start=1):
            if isinstance(item, dict):
                item = entry(item.get("name"), item.get("key"), item.get("admin", False),
                             f"entry {i}")  # fmt: skip
            items.append(item)
        items.extend(env_entries)
        check_unique(items)
        return cls(tuple(items))

    def identify(self, key: bytes) -> Principal | None:
        """The principal of ``key``, or None; every digest is compared, in constant time."""
        given = digest_of(key)
        found = None
        for item in self.entries:
            if hmac.compare_digest(given, item.digest):
                found = item.principal
        return found

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def names(self) -> list[str]:
        """The principals' names, in order."""
        return [item.principal.name for item in self.entries]
