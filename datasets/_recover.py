"""``groundmap recover``: copy every intact record of a damaged MCAP into a sound file.

The damage-tolerant walk (:class:`datasets._mcap_scan.McapScan`) yields what is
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

from ._atomic import atomic_path
from ._mcap_io import DEFAULT_CHUNK_SIZE, METADATA_NAME
from ._mcap_scan import Damage, McapScan

RECOVERY_NAME = "groundmap-recovery"
#: Schemas whose messages are a session's frames.
_IMAGE_SCHEMAS = ("sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Image", "foxglove.CompressedImage",
                  "foxglove.RawImage")


#: Metadata lists with one entry per frame (by frame index): kept for the frames recovered.
PER_FRAME_KEYS = ("true_poses", "true_scales")


def fit_metadata(strings: dict[str, str], kept: list[int]) -> tuple[dict[str, str], str | None]:
    """The ``groundmap`` metadata of a copy that kept the frames ``kept`` (their indices, in order).

    A survey is taken column by column, so a copy that kept the first whole
    columns keeps a grid of fewer columns; any other loss leaves a free path
    (no plan), which ``map build`` mosaics from the poses. Lists of one entry
    per frame (:data:`PER_FRAME_KEYS`) keep the entries of the frames kept.
    Returns the strings and a note of what changed to the plan (None: nothing).
    """
    out = dict(strings)
    for key in PER_FRAME_KEYS:
        try:
            values = json.loads(out[key]) if key in out else None
        except ValueError:
            continue
        if isinstance(values, list) and len(values) != len(kept):
            if all(0 <= k < len(values) for k in kept):
                out[key] = json.dumps([values[k] for k in kept])
            else:
                del out[key]
    if "plan" not in strings:
        return out, None
    try:
        plan = json.loads(strings["plan"])
        columns, stops = int(plan["columns"]), int(plan["stops"])
    except (ValueError, KeyError, TypeError):
        return out, None
    if kept == list(range(columns * stops)):
        return out, None
    if kept and kept == list(range(len(kept))) and len(kept) % stops == 0:
        plan["columns"] = len(kept) // stops
        out["plan"] = json.dumps(plan, sort_keys=True)
        return out, f"plan cut to the {plan['columns']} whole column(s) of {stops} stops that were recovered"
    del out["plan"]
    out["path"] = json.dumps("free")
    return out, (f"plan of {columns}x{stops} stops dropped: {len(kept)} frames were recovered; "
                 "the survey is mosaicked as a free path")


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
    plan_note: str | None = None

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
        if self.plan_note:
            lines.append(f"  {self.plan_note}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"source": str(self.source), "messages": dict(self.messages), "orphans": self.orphans,
                "source_complete": self.complete, "plan": self.plan_note,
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
        images = any(s.name in _IMAGE_SCHEMAS for s in schemas.values())   # JPEG/PNG: zstd gains nothing
        writer = Writer(f, chunk_size=DEFAULT_CHUNK_SIZE,
                        compression=CompressionType.NONE if images else CompressionType.ZSTD)
        writer.start(profile=header.profile if header else "", library=header.library if header else "")
        new_schema: dict[int, int] = {0: 0}
        new_channel: dict[int, int] = {}
        metadata: list[tuple[str, dict]] = []   # written last, the plan fitted to the frames kept
        kept_frames: dict[str, list[int]] = {}   # image topic -> sequence numbers (frame indices) copied
        image_topics = {c.topic for c in channels.values()
                        if c.schema_id in schemas and schemas[c.schema_id].name in _IMAGE_SCHEMAS}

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
                topic = channels[record.channel_id].topic
                result.messages[topic] += 1
                if topic in image_topics:
                    kept_frames.setdefault(topic, []).append(int(record.sequence))
            elif isinstance(record, Metadata):
                metadata.append((record.name, dict(record.metadata)))
            elif isinstance(record, Attachment):
                writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type,
                                      record.data)
                result.attachments += 1
        kept = max(kept_frames.values(), key=len, default=[])
        for name, strings in metadata:
            if name == METADATA_NAME:
                strings, result.plan_note = fit_metadata(strings, kept)
            writer.add_metadata(name, strings)
            result.metadata += 1
        result.damage, result.complete = list(scan.damage), scan.complete
        note = result.to_dict()
        writer.add_metadata(RECOVERY_NAME, {k: json.dumps(v) for k, v in note.items()})
        now = time.time_ns()
        writer.add_attachment(now, now, f"{RECOVERY_NAME}.json", "application/json",
                              json.dumps(note, indent=1).encode())
        writer.finish()
    return result
