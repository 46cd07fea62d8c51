# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""rosbag2-compatible MCAP bags (what ``ros2 bag record -s mcap`` writes and ``ros2 bag play`` reads).

A bag is a folder: ``<name>_0.mcap`` + ``metadata.yaml`` (rosbag2 metadata version 9). The MCAP file has the
header profile ``ros2``; one Schema per message type named ``pkg/msg/Type`` with encoding ``ros2msg`` whose
data is the type's ``.msg`` text followed by every dependency once (a line of 80 ``=``, ``MSG: pkg/Type``,
its text); channels with message encoding ``cdr`` and metadata ``offered_qos_profiles`` (YAML) and
``topic_type_hash`` (RIHS01, from ``share/<pkg>/msg/<Type>.json``); chunks (zstd by default) and a summary
with the Statistics record (rosbag2 requires it). ``log_time`` is the receive time and drives playback.

Definitions and hashes come from the installed interface packages (``share/<pkg>/msg/`` of an ament prefix).
"""
from __future__ import annotations

import json
import os
import pathlib
import re
import sys

import yaml

SEPARATOR = "=" * 80
PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
              "uint32", "int64", "uint64", "string", "wstring"}
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)(\[[^\]]*\])?\s+[A-Za-z0-9_]+")


def _share(pkg):
    """``share/<pkg>`` of the first ament prefix (``$AMENT_PREFIX_PATH``, then this Python's prefix) holding it."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    for prefix in prefixes:
        d = pathlib.Path(prefix) / "share" / pkg
        if (d / "msg").is_dir():
            return d
    raise FileNotFoundError(f"interface package {pkg} not found under {prefixes} (is AMENT_PREFIX_PATH set?)")


def _split(type_name):
    """'pkg/msg/Type' or 'pkg/Type' -> (pkg, Type)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r}")


def msg_text(type_name) -> str:
    """The ``.msg`` definition of ``pkg/msg/Type`` as installed."""
    pkg, name = _split(type_name)
    return (_share(pkg) / "msg" / f"{name}.msg").read_text()


def _dependencies(pkg, text):
    deps = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        m = _FIELD.match(line)
        if not m:
            continue
        base = re.sub(r"<=\d+$", "", m.group(1))
        if base in PRIMITIVES or base.startswith(("string<", "wstring<")):
            continue
        if base == "Header":
            deps.append("std_msgs/Header")
        elif "/" in base:
            deps.append(base.replace("/msg/", "/"))
        else:
            deps.append(f"{pkg}/{base}")
    return deps


def full_definition(type_name) -> str:
    """The ros2msg schema text: the type's text, then each dependency once (80 '=' line, 'MSG: pkg/Type',
    its text), depth-first in order of first use."""
    pkg, name = _split(type_name)
    root = msg_text(type_name)
    seen, order, stack = {f"{pkg}/{name}"}, [], list(reversed(_dependencies(pkg, root)))
    texts = {}
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        order.append(dep)
        texts[dep] = msg_text(dep)
        stack.extend(reversed(_dependencies(dep.split("/")[0], texts[dep])))
    parts = [root.rstrip("\n")]
    parts += [f"{SEPARATOR}\nMSG: {d}\n{texts[d].rstrip(chr(10))}" for d in order]
    return "\n".join(parts) + "\n"


def type_hash(type_name) -> str:
    """RIHS01 hash of ``pkg/msg/Type`` from the installed type description JSON."""
    pkg, name = _split(type_name)
    data = json.loads((_share(pkg) / "msg" / f"{name}.json").read_text())
    want = f"{pkg}/msg/{name}"
    return next(h["hash_string"] for h in data["type_hashes"] if h["type_name"] == want)


def _sections(definition: str) -> dict:
    """A ros2msg schema text -> {section name: its field and constant lines, comments and spacing dropped}
    (the root section is named ``""``)."""
    sections, name = {"": []}, ""
    for line in definition.splitlines():
        if line.startswith("=" * 10):
            continue
        if line.startswith("MSG: "):
            name = line[5:].strip().replace("/msg/", "/")
            sections[name] = []
            continue
        line = " ".join(line.split("#", 1)[0].split())
        if line:
            sections[name].append(line)
    return sections


def definition_mismatch(type_name: str, definition: bytes, metadata: dict) -> str | None:
    """Why messages recorded as ``type_name`` cannot be replayed as the installed type, or None if they can.

    A channel's recorded ``topic_type_hash`` (RIHS01) is compared with the installed type's; a bag without one
    (rosbag2 before Iron) has its ros2msg schema compared field by field (comments and spacing ignored). The
    CDR bytes of a changed definition do not decode as the installed type: subscribers would drop them
    silently, or read wrong values where the layouts happen to align."""
    try:
        installed = type_hash(type_name)
    except (FileNotFoundError, StopIteration, ValueError, KeyError) as e:
        return f"type {type_name} is not installed ({e})"
    recorded = metadata.get("topic_type_hash", "")
    if recorded:
        return None if recorded == installed else (f"recorded with another definition of {type_name} "
                                                   f"(type hash {recorded}, installed {installed})")
    text = definition.decode("utf-8", "replace")
    if _sections(text) == _sections(full_definition(type_name)):
        return None
    return f"recorded with another definition of {type_name} (its schema differs from the installed .msg files)"


def _duration(d):
    ns = int(getattr(d, "nanoseconds", 0))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_dicts(profiles) -> list[dict]:
    """rclpy QoSProfiles -> the rosbag2 v9 QoS dictionaries (policy names in lower case)."""
    out = []
    for q in profiles:
        out.append({"history": q.history.name.lower(), "depth": int(q.depth),
                    "reliability": q.reliability.name.lower(), "durability": q.durability.name.lower(),
                    "deadline": _duration(q.deadline), "lifespan": _duration(q.lifespan),
                    "liveliness": q.liveliness.name.lower(),
                    "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
                    "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)})
    return out


def qos_from_dicts(dicts):
    """rosbag2 QoS dictionaries (v9 names or v8 integers) -> rclpy QoSProfile of the first one (None if none)."""
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy

    if not dicts:
        return None
    d = dicts[0]

    def pol(enum, value):
        return enum(value) if isinstance(value, int) else enum[str(value).upper()]

    def dur(x):
        x = x or {}
        return Duration(seconds=int(x.get("sec", 0)), nanoseconds=int(x.get("nsec", 0)))

    history = pol(HistoryPolicy, d.get("history", "keep_last"))
    if history not in (HistoryPolicy.KEEP_LAST, HistoryPolicy.KEEP_ALL):
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(history=history, depth=max(1, int(d.get("depth", 10))),
                      reliability=pol(ReliabilityPolicy, d.get("reliability", "reliable")),
                      durability=pol(DurabilityPolicy, d.get("durability", "volatile")),
                      liveliness=pol(LivelinessPolicy, d.get("liveliness", "automatic")),
                      deadline=dur(d.get("deadline")), lifespan=dur(d.get("lifespan")),
                      liveliness_lease_duration=dur(d.get("liveliness_lease_duration")))


def bag_file(path) -> pathlib.Path:
    """A bag folder (its metadata.yaml's first file, else its only .mcap) or an .mcap file -> the file."""
    p = pathlib.Path(path)
    if p.is_dir():
        meta = p / "metadata.yaml"
        if meta.exists():
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            return p / info["relative_file_paths"][0]
        files = sorted(p.glob("*.mcap"))
        if not files:
            raise FileNotFoundError(f"no .mcap file in {p}")
        return files[0]
    if not p.exists():
        raise FileNotFoundError(f"no bag at {p}")
    return p


class BagWriter:
    """Writes one rosbag2 MCAP bag folder; :meth:`close` writes the summary and ``metadata.yaml``.

    A chunk is written when it exceeds ``chunk_size`` bytes and at every :meth:`flush`; what is written
    survives a killed process (the page cache keeps it; no fsync) and ``xdrr bag recover`` reads it back."""

    def __init__(self, folder, compression: str = "zstd", chunk_size: int = 1 << 20):
        from mcap.writer import CompressionType, Writer

        self.folder = pathlib.Path(folder)
        if self.folder.exists() and any(self.folder.iterdir()):
            raise FileExistsError(f"bag folder {self.folder} exists and is not empty")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / f"{self.folder.name}_0.mcap"
        self.compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                            "none": CompressionType.NONE}[compression]
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=self.compression)
        self._writer.start(profile="ros2", library="xdrr_ros mcap_recorder")
        self._file.flush()  # the header is on disk before the first message: a killed recorder leaves an MCAP
        self._schemas, self.topics = {}, {}   # type -> schema id; topic -> dict(type, channel, qos, count)
        self.first_ns, self.last_ns = None, None
        self.unflushed = 0  # messages in the open chunk (lost if the process is killed now)
        self.closed = False

    def add_topic(self, topic: str, type_name: str, qos_profiles=()) -> None:
        """Register a topic (once) with its type and the publishers' QoS profiles."""
        if topic in self.topics:
            return
        qos = qos_dicts(qos_profiles)
        metadata = {"offered_qos_profiles": yaml.safe_dump(qos, default_flow_style=False, sort_keys=False).strip()
                    if qos else "", "topic_type_hash": type_hash(type_name)}
        self._register(topic, type_name, full_definition(type_name).encode(), metadata, qos)

    def add_recorded_topic(self, topic: str, type_name: str, definition: bytes, metadata: dict) -> None:
        """Register a topic (once) with a schema and channel metadata as recorded (``offered_qos_profiles``
        YAML, ``topic_type_hash``), e.g. read back from another bag."""
        if topic in self.topics:
            return
        qos = yaml.safe_load(metadata.get("offered_qos_profiles") or "[]") or []
        self._register(topic, type_name, definition, metadata, qos)

    def _register(self, topic, type_name, definition, metadata, qos):
        """Register a new topic's schema (once per type) and channel; ``qos``: its QoS dictionaries, as in
        ``metadata``'s ``offered_qos_profiles``."""
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(name=type_name, encoding="ros2msg",
                                                                    data=definition)
        metadata = dict(metadata)
        channel = self._writer.register_channel(topic=topic, message_encoding="cdr",
                                                schema_id=self._schemas[type_name], metadata=metadata)
        self.topics[topic] = {"type": type_name, "channel": channel, "qos": qos, "count": 0,
                              "hash": metadata.get("topic_type_hash", "")}

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of a registered topic."""
        t = self.topics[topic]
        self._writer.add_message(channel_id=t["channel"], log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                                 sequence=t["count"])
        t["count"] += 1
        self.unflushed += 1
        self.first_ns = log_time_ns if self.first_ns is None else min(self.first_ns, log_time_ns)
        self.last_ns = log_time_ns if self.last_ns is None else max(self.last_ns, log_time_ns)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t["count"] for t in self.topics.values())

    def flush(self) -> None:
        """Write the open chunk (if it holds messages) and flush the file: what was written survives a kill."""
        if self.unflushed and not self.closed:
            self._writer.flush()
            self.unflushed = 0

    def close(self) -> None:
        """Finish the MCAP (summary, Statistics) and write ``metadata.yaml``; idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()
        self.unflushed = 0
        (self.folder / "metadata.yaml").write_text(yaml.safe_dump(self.metadata(), sort_keys=False))

    def abandon(self) -> None:
        """Close the file as it is, unfinalised (after a write error): its complete chunks stay recoverable."""
        if not self.closed:
            self.closed = True
            try:
                self._file.close()
            except OSError:
                pass  # the buffered tail could not be written either: the complete chunks are what is kept

    def metadata(self) -> dict:
        """The rosbag2 ``metadata.yaml`` content (version 9)."""
        start = self.first_ns or 0
        duration = 0 if self.first_ns is None else self.last_ns - self.first_ns
        count = self.message_count
        return {"rosbag2_bagfile_information": {
            "version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start}, "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": k, "type": t["type"], "serialization_format": "cdr",
                                    "offered_qos_profiles": t["qos"], "type_description_hash": t["hash"]},
                 "message_count": t["count"]} for k, t in self.topics.items()],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": None, "ros_distro": "jazzy"}}
