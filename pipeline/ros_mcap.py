"""Writing ROS 2 messages into MCAP: CDR via rosbags, full ros2msg schema text, latched-topic QoS.

Used by the output writer and by the sample-log synthesiser, so both produce files that
``ros2 bag``, Foxglove, rosbags and the mcap reader all read.
"""

from __future__ import annotations

from typing import IO, Any

from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_typestore

#: Offered QoS that makes ``ros2 bag play`` republish a topic as transient-local (latched).
LATCHED_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)

_TYPESTORE = None


def typestore():
    """The ROS 2 Humble typestore (built once; it is immutable in use)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
    return _TYPESTORE


class RosMcapWriter:
    """An MCAP writer for ROS 2 messages: one schema per type, one channel per topic.

    ``stream`` is an open binary file; the caller owns opening, atomic renaming and closing it.
    ``chunk_size`` (bytes) is the mcap writer's chunk threshold.
    """

    def __init__(
        self, stream: IO[bytes], *, compression: CompressionType = CompressionType.ZSTD, chunk_size: int = 1024 * 1024
    ) -> None:
        self._writer = Writer(stream, compression=compression, chunk_size=chunk_size)
        self._writer.start(profile="ros2", library="hexpath")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequence: dict[str, int] = {}

    @property
    def raw(self) -> Writer:
        """The underlying mcap Writer (for copying records of an input file through unchanged)."""
        return self._writer

    def schema_id(self, msgtype: str) -> int:
        if msgtype not in self._schemas:
            text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
            self._schemas[msgtype] = self._writer.register_schema(
                name=msgtype, encoding="ros2msg", data=text.encode()
            )
        return self._schemas[msgtype]

    def add_topic(self, topic: str, msgtype: str, *, latched: bool = False) -> int:
        """Register ``topic`` (idempotent); latched topics carry transient-local QoS metadata."""
        if topic in self._channels:
            return self._channels[topic][0]
        metadata = {"offered_qos_profiles": LATCHED_QOS} if latched else {}
        cid = self._writer.register_channel(
            topic=topic, message_encoding="cdr", schema_id=self.schema_id(msgtype), metadata=metadata
        )
        self._channels[topic] = (cid, msgtype)
        self._sequence[topic] = 0
        return cid

    def write(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Serialise ``msg`` (a rosbags message object) to CDR on a registered topic."""
        data = typestore().serialize_cdr(msg, self._channels[topic][1])
        self.write_cdr(topic, bytes(data), log_time_ns, publish_time_ns)

    def write_cdr(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Write already serialised CDR bytes of the topic's type on a registered topic."""
        cid = self._channels[topic][0]
        self._writer.add_message(
            channel_id=cid,
            log_time=int(log_time_ns),
            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
            data=data,
            sequence=self._sequence[topic],
        )
        self._sequence[topic] += 1

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name=name, data=data)

    def finish(self) -> None:
        self._writer.finish()
