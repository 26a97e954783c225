"""Message definitions and QoS as rosbag2 records them.

* :func:`message_definition`: the full text of a message type with all its dependencies, exactly as
  rosbag2's ``MessageDefinitionCache::get_full_text`` builds it (``rosbag2_storage_mcap``), from the
  installed ``.msg`` files (IDL fallback, encoding ``ros2idl``, when only an ``.idl`` exists);
  tf2_msgs/msg/TFMessage from ``config/tf2_msgs/msg/TFMessage.msg`` when tf2_msgs is not
  installed (:data:`SHIPPED_DEFINITIONS`);
* :func:`type_description_hash`: ``RIHS01_...`` from the installed type description ``.json`` (for
  TFMessage without tf2_msgs: the shipped one);
* :class:`QosDescription` and :func:`render_qos_profiles`: a publisher's offered QoS and the
  ``offered_qos_profiles`` YAML (rosbag2 metadata version 9).

Needs only the standard library; ``ament_index_python`` is used when available to locate the
packages, otherwise ``AMENT_PREFIX_PATH`` is scanned.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

__all__ = [
    "INFINITE_DURATION",
    "QosDescription",
    "full_type_name",
    "message_definition",
    "render_qos_profiles",
    "type_description_hash",
    "yaml_sequence",
]

_SEPARATOR = "=" * 80 + "\n"

# RMW_DURATION_INFINITE as rosbag2 (Jazzy, Fast DDS) writes it.
INFINITE_DURATION = (9223372036, 854775807)

# --------------------------------------------------------------------------
# QoS
# --------------------------------------------------------------------------

_RELIABILITY = ("reliable", "best_effort", "system_default", "best_available", "unknown")
_DURABILITY = ("volatile", "transient_local", "system_default", "best_available", "unknown")
_HISTORY = ("keep_last", "keep_all", "system_default", "unknown")
_LIVELINESS = ("automatic", "manual_by_topic", "system_default", "best_available", "unknown")


@dataclass(frozen=True)
class QosDescription:
    """Offered QoS of one publisher, as recorded in ``offered_qos_profiles``.

    Values use rmw's string names (rosbag2 metadata version 9).
    Durations are ``(sec, nsec)``; the default is RMW_DURATION_INFINITE,
    which is what Fast DDS reports for an unset deadline/lifespan/lease.
    """

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10
    liveliness: str = "automatic"
    deadline: tuple[int, int] = INFINITE_DURATION
    lifespan: tuple[int, int] = INFINITE_DURATION
    liveliness_lease_duration: tuple[int, int] = INFINITE_DURATION
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        for name, allowed in (("reliability", _RELIABILITY), ("durability", _DURABILITY),
                              ("history", _HISTORY), ("liveliness", _LIVELINESS)):
            value = getattr(self, name)
            if value not in allowed:
                raise ValueError(f"QoS {name} must be one of {allowed}, got {value!r}")
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 0:
            raise ValueError(f"QoS depth must be a non-negative int, got {self.depth!r}")
        for name in ("deadline", "lifespan", "liveliness_lease_duration"):
            sec, nsec = getattr(self, name)
            if sec < 0 or nsec < 0:
                raise ValueError(f"QoS {name} must be non-negative, got {(sec, nsec)!r}")

    def yaml_lines(self) -> list[str]:
        """The mapping in rosbag2's key order (``convert<Rosbag2QoS>::encode``)."""
        lines = [
            f"history: {self.history}",
            f"depth: {self.depth}",
            f"reliability: {self.reliability}",
            f"durability: {self.durability}",
        ]
        for name in ("deadline", "lifespan"):
            sec, nsec = getattr(self, name)
            lines += [f"{name}:", f"  sec: {int(sec)}", f"  nsec: {int(nsec)}"]
        lines.append(f"liveliness: {self.liveliness}")
        sec, nsec = self.liveliness_lease_duration
        lines += ["liveliness_lease_duration:", f"  sec: {int(sec)}", f"  nsec: {int(nsec)}"]
        lines.append("avoid_ros_namespace_conventions: "
                     + ("true" if self.avoid_ros_namespace_conventions else "false"))
        return lines


def yaml_sequence(items: Sequence[list[str]], indent: int) -> list[str]:
    """Block sequence of mappings (each given as its lines), indented by ``indent`` spaces."""
    pad = " " * indent
    out = []
    for lines in items:
        for i, line in enumerate(lines):
            out.append(pad + ("- " if i == 0 else "  ") + line)
    return out


def render_qos_profiles(profiles: Sequence[QosDescription]) -> str:
    """Channel metadata ``offered_qos_profiles``: YAML list like
    ``rosbag2_storage::serialize_rclcpp_qos_vector`` (yaml-cpp Dump, no
    trailing newline)."""
    if not profiles:
        return "[]"
    return "\n".join(yaml_sequence([p.yaml_lines() for p in profiles], 0))


# --------------------------------------------------------------------------
# Message definitions (rosbag2_storage_mcap/src/message_definition_cache.cpp)
# --------------------------------------------------------------------------

_PACKAGE_TYPENAME_RE = re.compile(
    r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_MSG_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_FIELD_TYPE_RE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVE_TYPES = frozenset([
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string"])


class _DefinitionNotFound(LookupError):
    pass


def _split_type(type_name: str) -> tuple[str, str, str]:
    m = _PACKAGE_TYPENAME_RE.match(type_name)
    if not m:
        raise ValueError(f"message type {type_name!r} is not of the form pkg/msg/Type")
    return m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)


def full_type_name(msg_type: str) -> str:
    """``pkg/msg/Type`` for ``pkg/msg/Type`` or ``pkg/Type``; ``ValueError`` for other forms."""
    package, namespace, name = _split_type(msg_type)
    return f"{package}/{namespace}/{name}"


@cache
def _share_dir(package: str) -> str | None:
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        pass
    else:
        try:
            return get_package_share_directory(package, print_warning=False)
        except (PackageNotFoundError, ValueError, LookupError):
            pass
    # Fallback: scan AMENT_PREFIX_PATH for <prefix>/share/<package>.
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix and os.path.isdir(os.path.join(prefix, "share", package)):
            return os.path.join(prefix, "share", package)
    return None


#: Interface files shipped in config/ for types whose package a ROS install from wheels lacks
#: (tf2_msgs): the ``.msg`` and the type description ``.json`` (with its RIHS01 hash), used only
#: when the package is not installed; the path below config/ without the extension.
SHIPPED_DEFINITIONS = {"tf2_msgs/msg/TFMessage": "tf2_msgs/msg/TFMessage"}


def _interface_file(type_name: str, ext: str) -> str:
    package, namespace, name = _split_type(type_name)
    share = _share_dir(package)
    shipped = SHIPPED_DEFINITIONS.get(f"{package}/{namespace}/{name}")
    if share is None and shipped is not None and ext in (".msg", ".json"):
        from parachute_sim.physics.parameters import config_dir
        return str(config_dir() / (shipped + ext))
    if share is None:
        raise _DefinitionNotFound(f"package {package!r} not found (AMENT_PREFIX_PATH?)")
    path = os.path.join(share, namespace, name + ext)
    if not os.path.isfile(path):
        raise _DefinitionNotFound(f"{path} does not exist")
    return path


@cache
def _load_spec(fmt: str, type_name: str) -> tuple[str, tuple[str, ...]]:
    """(text, sorted dependencies) of one .msg/.idl file, parsed as rosbag2 does."""
    path = _interface_file(type_name, ".msg" if fmt == "msg" else ".idl")
    with open(path, encoding="utf-8", newline="") as f:
        text = f.read()
    package = _split_type(type_name)[0]
    deps = set()
    if fmt == "msg":
        for m in _MSG_FIELD_TYPE_RE.finditer(text):
            t = m.group(1)
            if t in _PRIMITIVE_TYPES:
                continue
            deps.add(t if "/" in t else f"{package}/{t}")
    else:
        deps.update(m.group(1) for m in _IDL_FIELD_TYPE_RE.finditer(text))
    return text, tuple(sorted(deps))  # std::set<std::string> order


def _full_text(fmt: str, root: str) -> str:
    seen = set()
    label = "MSG: " if fmt == "msg" else "IDL: "

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise ValueError(f"max recursion depth reached resolving definition of {root}")
        text, deps = _load_spec(fmt, name)
        result = text
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                result += "\n" + _SEPARATOR + label + dep + "\n" + append(dep, depth - 1)
        return result

    if fmt == "msg":
        return append(root, 50)
    return _SEPARATOR + label + root + "\n" + append(root, 50)


@cache
def message_definition(msg_type: str) -> tuple[str, str]:
    """``(schema_encoding, full_text)`` for ``msg_type`` exactly as rosbag2
    stores it: ``('ros2msg', text)``, or ``('ros2idl', text)`` when only an
    ``.idl`` is installed.  Raises ``ValueError`` if nothing is found."""
    try:
        return "ros2msg", _full_text("msg", msg_type)
    except _DefinitionNotFound as msg_err:
        try:
            return "ros2idl", _full_text("idl", msg_type)
        except _DefinitionNotFound:
            raise ValueError(f"no message definition found for {msg_type!r}: {msg_err}") from None


@cache
def type_description_hash(msg_type: str) -> str:
    """``RIHS01_<sha256>`` from the installed ``<Type>.json``, or '' if absent."""
    full = full_type_name(msg_type)
    try:
        path = _interface_file(msg_type, ".json")
        with open(path, encoding="utf-8") as f:
            desc = json.load(f)
    except (_DefinitionNotFound, OSError, ValueError):
        return ""
    for entry in desc.get("type_hashes", []):
        if entry.get("type_name") == full:
            return str(entry.get("hash_string", ""))
    return ""
