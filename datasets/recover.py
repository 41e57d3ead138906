"""``groundmap recover``: copy every intact record of a damaged MCAP into a sound file.

The damage-tolerant walk (:class:`datasets.mcap_scan.McapScan`) yields what is
intact: chunks that pass their CRC, records up to a cut. This module writes
those records again with a fresh MCAP writer, which regenerates the indexes,
summary and footer, so every reader (ours, ``rosbags``, Foxglove) opens the
result. It works on any MCAP file, not only sessions. A metadata record and
an attachment named ``groundmap-recovery`` say what was lost.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.writer import CompressionType, Writer

from .atomic import atomic_path
from .mcap_io import DEFAULT_CHUNK_SIZE
from .mcap_scan import Damage, McapScan

RECOVERY_NAME = "groundmap-recovery"


@dataclass
class RecoverResult:
    """What was copied and what could not be."""

    source: Path
    out: Path
    messages: Counter = field(default_factory=Counter)  # by topic
    metadata: int = 0
    attachments: int = 0
    orphans: int = 0
    damage: list[Damage] = field(default_factory=list)
    complete: bool = True

    def render(self) -> str:
        total = sum(self.messages.values())
        lines = [f"groundmap: recovered {total} message(s) from {self.source} into {self.out}"]
        lines += [f"  {topic}: {n}" for topic, n in sorted(self.messages.items())]
        if self.damage:
            lost = sum(d.length for d in self.damage)
            lines.append(f"  skipped {len(self.damage)} damaged part(s), {lost} bytes:")
            lines += [f"    {d.describe()}" for d in self.damage]
        if not self.complete:
            lines.append("  the source was not finished by its writer (no footer); the copy is finished")
        if self.orphans:
            lines.append(f"  {self.orphans} message(s) lost with their channel record")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"source": str(self.source), "messages": dict(self.messages), "orphans": self.orphans,
                "source_complete": self.complete,
                "damage": [{"offset": d.offset, "length": d.length, "reason": d.reason} for d in self.damage]}


def _definitions(path: Path) -> tuple[dict[int, Schema], dict[int, Channel], Header | None]:
    """Every schema and channel anywhere in the file (a lost chunk's may be repeated in the summary)."""
    schemas, channels, header = {}, {}, None
    with McapScan(path) as scan:
        for record in scan.records():
            if isinstance(record, Schema):
                schemas.setdefault(record.id, record)
            elif isinstance(record, Channel):
                channels.setdefault(record.id, record)
            elif isinstance(record, Header) and header is None:
                header = record
    return schemas, channels, header


def recover(source, out) -> RecoverResult:
    """Rewrite the intact records of ``source`` into the sound MCAP file ``out`` (atomically).

    Parameters
    ----------
    source : path-like
        A truncated or damaged ``.mcap`` file.
    out : path-like
        The file to write.

    Returns
    -------
    RecoverResult

    Raises
    ------
    UserError
        The source is missing, empty or not MCAP; ``out`` cannot be written.
    """
    source, out = Path(source), Path(out)
    schemas, channels, header = _definitions(source)
    result = RecoverResult(source, out)
    with atomic_path(out) as tmp, open(tmp, "wb") as f, McapScan(source) as scan:
        writer = Writer(f, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile=header.profile if header else "", library=header.library if header else "")
        new_schema: dict[int, int] = {0: 0}
        new_channel: dict[int, int] = {}

        def channel_id(old: int) -> int | None:
            if old in new_channel:
                return new_channel[old]
            channel = channels.get(old)
            if channel is None or channel.schema_id not in schemas and channel.schema_id != 0:
                return None
            if channel.schema_id not in new_schema:
                s = schemas[channel.schema_id]
                new_schema[s.id] = writer.register_schema(s.name, s.encoding, s.data)
            new_channel[old] = writer.register_channel(channel.topic, channel.message_encoding,
                                                       new_schema[channel.schema_id], dict(channel.metadata))
            return new_channel[old]

        for record in scan.records():
            if isinstance(record, Message):
                cid = channel_id(record.channel_id)
                if cid is None:
                    result.orphans += 1
                    continue
                writer.add_message(cid, record.log_time, record.data, record.publish_time, record.sequence)
                result.messages[channels[record.channel_id].topic] += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                result.metadata += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                      record.data)
                result.attachments += 1
        result.damage, result.complete = list(scan.damage), scan.complete
        note = result.to_dict()
        writer.add_metadata(RECOVERY_NAME, {k: json.dumps(v) for k, v in note.items()})
        now = time.time_ns()
        writer.add_attachment(now, now, f"{RECOVERY_NAME}.json", "application/json",
                              json.dumps(note, indent=1).encode())
        writer.finish()
    return result
