"""Rosbag2-compatible MCAP bags without rosbag2: a chunked writer, two readers, reindexing.

No rclpy here (the recorder and replay nodes wrap this module).

Format: a rosbag2 bag *directory* holding ``<name>.mcap`` and ``metadata.yaml``
(version 9, Jazzy), exactly what ``rosbags.rosbag2.Writer(version=9,
storage_plugin=StoragePlugin.MCAP)`` writes: MCAP profile ``ros2``, one schema
per type (``pkg/msg/Type``, encoding ``ros2msg``, the ``.msg`` text with its
dependencies), channels with message encoding ``cdr`` and the channel metadata
``offered_qos_profiles``, a Statistics record, and the message log time =
receive time in ns.  ``ros2 bag info/play`` and Foxglove open it.

Chunking (:class:`BagWriter`): rosbags' MCAP storage keeps the open chunk in
memory and only writes it out at 1 MiB.  :class:`BagWriter` closes the chunk
earlier - at ``chunk_bytes`` or after ``flush_interval`` seconds, whichever
comes first - and flushes the file, so a recorder that is killed (SIGKILL,
power loss) leaves an MCAP whose complete chunks are on disk.  Such a file has
no summary/footer and no ``metadata.yaml``; :func:`iter_stream` reads it up to
the last complete chunk and :func:`reindex` turns it back into a complete bag
(what ``ros2 bag reindex`` does for rosbag2).  The chunk hook uses rosbags'
``McapWriter.close_chunk`` (rosbags is pinned in pyproject.toml).

Readers: :func:`read_messages` decodes with ``rosbags.highlevel.AnyReader``
(the definitions stored in the bag) and :func:`read_messages_mcap` with
``mcap.reader`` + ``mcap_ros2.decoder`` - two independent implementations, so
the tests read every recorded bag with both.
"""
from __future__ import annotations

import re
import shutil
import struct
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple, Sequence

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

BAG_VERSION = 9
DEFAULT_CHUNK_BYTES = 256 * 1024
DEFAULT_FLUSH_INTERVAL = 1.0   # s

_TYPESTORE = None


def typestore():
    """The ROS 2 Jazzy typestore (message definitions and RIHS01 hashes), built once."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


class BagError(RuntimeError):
    """A bag cannot be written or read (the message says why and what to do)."""


# --------------------------------------------------------------------------- QoS

def qos(reliable: bool = True, transient_local: bool = False, depth: int = 10,
        keep_all: bool = False) -> Qos:
    """A rosbags :class:`Qos` (what ``offered_qos_profiles`` stores) from the usual knobs."""
    inf = QosTime(2147483647, 4294967295)   # rmw's "infinite" as rosbag2 writes it
    return Qos(history=QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST, depth=int(depth),
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               deadline=inf, lifespan=inf, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=inf, avoid_ros_namespace_conventions=False)


# --------------------------------------------------------------------------- writer

@dataclass
class TopicCount:
    topic: str
    msgtype: str
    count: int = 0


class BagWriter:
    """A rosbag2 v9 MCAP bag directory, written in small flushed chunks.

    ``add_topic(topic, msgtype, offered_qos)`` once per topic, then
    ``write(topic, log_time_ns, cdr_bytes)``; ``close()`` writes the summary and
    ``metadata.yaml``.  ``custom_data`` lands in metadata.yaml's
    ``custom_data`` (strings).  Use as a context manager.
    """

    def __init__(self, path, chunk_bytes: int = DEFAULT_CHUNK_BYTES,
                 flush_interval: float = DEFAULT_FLUSH_INTERVAL, custom_data: dict | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f"{self.path} exists already; choose a new --out folder (bags are never overwritten)")
        if chunk_bytes < 1:
            raise BagError(f"chunk_bytes must be >= 1, got {chunk_bytes}")
        self.chunk_bytes = int(chunk_bytes)
        self.flush_interval = float(flush_interval)
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        for k, v in (custom_data or {}).items():
            self._writer.set_custom_data(str(k), str(v))
        self._writer.open()
        storage = self._writer.storage
        if not (hasattr(storage, "close_chunk") and hasattr(storage, "chunk") and hasattr(storage, "bio")):
            raise BagError("this rosbags version's MCAP writer has no chunk hook; install the pinned rosbags")
        self._storage = storage
        self._conns: dict[str, object] = {}
        self.topics: dict[str, TopicCount] = {}
        self._last_flush = time.monotonic()
        self.chunks_flushed = 0
        self.closed = False

    @property
    def mcap_path(self) -> Path:
        return self._storage.path

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos] = (),
                  msgdef: str | None = None, rihs01: str | None = None) -> None:
        """Register ``topic`` (``pkg/msg/Type``); the definition comes from the Jazzy typestore
        unless ``msgdef`` and ``rihs01`` are given (types outside common_interfaces)."""
        if topic in self._conns:
            raise BagError(f"topic {topic!r} added twice")
        if msgdef is None or rihs01 is None:
            ts = typestore()
            if msgtype not in ts.fielddefs:
                raise BagError(f"{msgtype} is not a ROS 2 Jazzy type known to rosbags; pass msgdef and rihs01")
            conn = self._writer.add_connection(topic, msgtype, typestore=ts, offered_qos_profiles=list(offered_qos))
        else:
            conn = self._writer.add_connection(topic, msgtype, msgdef=msgdef, rihs01=rihs01,
                                               offered_qos_profiles=list(offered_qos))
        self._conns[topic] = conn
        self.topics[topic] = TopicCount(topic, msgtype)

    def has_topic(self, topic: str) -> bool:
        return topic in self._conns

    def write(self, topic: str, log_time_ns: int, data: bytes | memoryview) -> None:
        conn = self._conns.get(topic)
        if conn is None:
            raise BagError(f"write to unregistered topic {topic!r}")
        self._writer.write(conn, int(log_time_ns), bytes(data))
        self.topics[topic].count += 1
        if self._storage.chunk.bio.tell() >= self.chunk_bytes:
            self.flush()

    def maybe_flush(self) -> None:
        """Flush if ``flush_interval`` has passed since the last flush (call from a timer)."""
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and push the file to the OS."""
        if self.closed:
            return
        if self._storage.chunk.msgs:
            self._storage.close_chunk()
            self.chunks_flushed += 1
        self._storage.bio.flush()
        self._last_flush = time.monotonic()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def counts(self) -> dict[str, int]:
        return {t: c.count for t, c in self.topics.items()}

    def close(self) -> None:
        if not self.closed:
            self._writer.close()
            set_ros_distro(self.path)
            self.closed = True

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: what metadata.yaml says recorded the bag (rosbags writes its own name there)
ROS_DISTRO = "jazzy"


def set_ros_distro(path, distro: str = ROS_DISTRO) -> None:
    """Put ``ros_distro: <distro>`` into a bag directory's metadata.yaml (the line rosbags writes)."""
    meta = Path(path) / "metadata.yaml"
    text = meta.read_text()
    new = re.sub(r"(?m)^(\s*ros_distro:\s*)\S+\s*$", lambda m: m.group(1) + distro, text)
    if new != text:
        meta.write_text(new)


# --------------------------------------------------------------------------- readers

class BagMessage(NamedTuple):
    topic: str
    msgtype: str
    log_time_ns: int
    msg: object          # decoded message (attribute names as in the .msg)


def bag_mcap_files(path) -> list[Path]:
    p = Path(path)
    if p.is_file():
        return [p]
    files = sorted(p.glob("*.mcap"))
    if not files:
        raise BagError(f"{p}: no .mcap file (is this a bag directory?)")
    return files


def is_finalised(path) -> bool:
    """True when the bag directory has metadata.yaml and its MCAP has a footer."""
    p = Path(path)
    if p.is_dir() and not (p / "metadata.yaml").exists():
        return False
    for f in bag_mcap_files(p):
        with open(f, "rb") as fh:
            fh.seek(0, 2)
            if fh.tell() < 45:
                return False
            fh.seek(-8, 2)
            if fh.read(8) != b"\x89MCAP0\r\n":
                return False
    return True


def _need_finalised(path) -> None:
    if not is_finalised(path):
        raise BagError(f"{path} was not finalised (recorder killed?): run "
                       f"`python -m khalasi_bringup reindex {path}` first")


def deserialize_cdr(store, raw: bytes | memoryview, typename: str):
    """rosbags' CDR deserialisation, tolerating the alignment padding Fast CDR leaves at the end.

    rosbags accepts at most 3 trailing bytes, but Fast CDR (rclpy, the nodes)
    aligns an empty trailing float64 sequence to 8 bytes - e.g. ``energy``'s
    empty ``effort`` - and leaves 4.  Up to 7 zero-or-padding bytes after the
    last field are accepted here; anything longer is still an error.
    """
    from rosbags.serde import SerdeError

    try:
        return store.deserialize_cdr(raw, typename)
    except SerdeError as e:
        if "size mismatch" not in str(e) or bytes(raw[:2]) not in (b"\x00\x00", b"\x00\x01"):
            raise
        msgdef = store.get_msgdef(typename)
        func = msgdef.deserialize_cdr_le if raw[1] else msgdef.deserialize_cdr_be
        message, pos = func(raw[4:], 0, msgdef.cls, store)
        if len(raw) - (pos + 4) >= 8:
            raise
        return message


def read_messages(path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Decoded messages in log-time order, via rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader

    _need_finalised(path)
    want = set(topics) if topics is not None else None
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if want is None or c.topic in want]
        for conn, t, raw in reader.messages(connections=conns):
            yield BagMessage(conn.topic, conn.msgtype, t, deserialize_cdr(reader.typestore, raw, conn.msgtype))


def read_messages_mcap(path, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """Decoded messages in log-time order, via mcap's reader and the mcap_ros2 decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    want = list(topics) if topics is not None else None
    for f in bag_mcap_files(path):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for schema, channel, message, decoded in reader.iter_decoded_messages(topics=want,
                                                                                 log_time_order=True):
                yield BagMessage(channel.topic, schema.name, message.log_time, decoded)


@dataclass
class BagInfo:
    """What ``ros2 bag info`` shows, read from metadata.yaml."""

    path: Path
    message_count: int
    duration_ns: int
    start_ns: int
    topics: dict[str, dict] = field(default_factory=dict)   # name -> {type, count, offered_qos}
    custom_data: dict = field(default_factory=dict)


def bag_info(path) -> BagInfo:
    import yaml

    p = Path(path)
    _need_finalised(p)
    meta = yaml.safe_load((p / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    topics = {}
    for t in meta["topics_with_message_count"]:
        tm = t["topic_metadata"]
        topics[tm["name"]] = {"type": tm["type"], "count": int(t["message_count"]),
                              "offered_qos": tm.get("offered_qos_profiles", [])}
    return BagInfo(p, int(meta["message_count"]), int(meta["duration"]["nanoseconds"]),
                   int(meta["starting_time"]["nanoseconds_since_epoch"]), topics, dict(meta.get("custom_data") or {}))


# --------------------------------------------------------------------------- truncated bags

@dataclass
class StreamContents:
    """The records of an MCAP read sequentially up to where it stops."""

    schemas: dict = field(default_factory=dict)     # id -> mcap Schema record
    channels: dict = field(default_factory=dict)    # id -> mcap Channel record
    messages: list = field(default_factory=list)    # mcap Message records, file order
    complete: bool = False                          # a footer was reached
    stop_reason: str = ""
    metadata: dict = field(default_factory=dict)    # MCAP metadata records name -> dict


def iter_stream(mcap_file) -> StreamContents:
    """Read an MCAP front to back, keeping every complete record before a truncation."""
    from mcap.records import Channel, Footer, Message, Metadata, Schema
    from mcap.stream_reader import StreamReader

    out = StreamContents()
    with open(mcap_file, "rb") as fh:
        try:
            for rec in StreamReader(fh, record_size_limit=1 << 31).records:
                if isinstance(rec, Schema):
                    out.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    out.channels[rec.id] = rec
                elif isinstance(rec, Message):
                    out.messages.append(rec)
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Footer):
                    out.complete = True
        except (EOFError, struct.error, ValueError, OSError, MemoryError) as e:
            out.stop_reason = f"{type(e).__name__}: {e}"
        except Exception as e:  # noqa: BLE001 - mcap raises its own types for a cut record
            out.stop_reason = f"{type(e).__name__}: {e}"
    return out


def reindex(path, keep_original: bool = True) -> dict[str, int]:
    """Rebuild a complete bag (summary, metadata.yaml) from a killed recorder's MCAP, in place.

    Keeps every message of the complete chunks; the cut-off tail is dropped.
    The original file is kept as ``<name>.mcap.truncated`` unless
    ``keep_original=False``.  Returns the message count per topic.
    """
    from rosbags.rosbag2.metadata import parse_qos

    p = Path(path)
    files = bag_mcap_files(p)
    if len(files) != 1:
        raise BagError(f"{p}: reindex handles one .mcap per bag, found {len(files)}")
    src = files[0]
    contents = iter_stream(src)
    if not contents.channels:
        raise BagError(f"{src}: no complete chunk to recover ({contents.stop_reason or 'empty'})")
    custom = {}
    meta_rec = contents.metadata.get("rosbag2", {}).get("serialized_metadata")
    if meta_rec:
        import yaml
        custom = dict((yaml.safe_load(meta_rec) or {}).get("custom_data") or {})
    ts = typestore()
    counts: dict[str, int] = {}
    with tempfile.TemporaryDirectory(dir=p.parent, prefix=f".{p.name}-reindex-") as tmp:
        new_dir = Path(tmp) / p.name
        with BagWriter(new_dir, custom_data=custom) as w:
            for _, ch in sorted(contents.channels.items()):
                schema = contents.schemas.get(ch.schema_id)
                msgtype = schema.name if schema is not None else ""
                qos_text = ch.metadata.get("offered_qos_profiles", "")
                offered = parse_qos(qos_text) if qos_text else []
                if msgtype in ts.fielddefs:
                    w.add_topic(ch.topic, msgtype, offered)
                else:
                    if schema is None:
                        raise BagError(f"{src}: channel {ch.topic} has no schema")
                    text = schema.data.decode()
                    types = get_types_from_msg(text.split("=" * 80)[0], msgtype)
                    ts.register(types)
                    w.add_topic(ch.topic, msgtype, offered, msgdef=text, rihs01=ts.hash_rihs01(msgtype))
                counts[ch.topic] = 0
            topic_of = {cid: ch.topic for cid, ch in contents.channels.items()}
            for m in sorted(contents.messages, key=lambda m: m.log_time):
                topic = topic_of.get(m.channel_id)
                if topic is None:
                    continue
                w.write(topic, m.log_time, m.data)
                counts[topic] += 1
        new_mcap = new_dir / f"{p.name}.mcap"
        if keep_original:
            src.replace(src.with_name(src.name + ".truncated"))
        else:
            src.unlink()
        shutil.move(str(new_mcap), str(p / f"{p.name}.mcap"))
        shutil.move(str(new_dir / "metadata.yaml"), str(p / "metadata.yaml"))
        set_ros_distro(p)
    return counts


__all__ = ["BAG_VERSION", "BagError", "BagInfo", "BagMessage", "BagWriter", "DEFAULT_CHUNK_BYTES",
           "DEFAULT_FLUSH_INTERVAL", "StreamContents", "bag_info", "bag_mcap_files", "is_finalised",
           "iter_stream", "qos", "read_messages", "read_messages_mcap", "reindex", "typestore"]
