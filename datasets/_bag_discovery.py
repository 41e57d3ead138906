"""Finding a bag and walking it: which files, topics, metadata and messages it holds.

:func:`load_bag` walks every file of a session (one ``.mcap`` or a rosbag2
folder's) with the damage-tolerant :class:`datasets._mcap_scan.McapScan` and
keeps what a session needs, before any message is decoded
(:mod:`datasets._session_decode` does that).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Header, Message, Metadata, Schema

from ..errors import UserError
from ._mcap_scan import Damage, McapScan
from ._mcap_writer import METADATA_NAME
from ._message_decoding import kind_of

#: Static transforms (the camera's mount) are kept with the image and pose messages.
TF_STATIC_TOPIC, TF_SCHEMA = "/tf_static", "tf2_msgs/msg/TFMessage"
#: The file that makes a folder a rosbag2 bag.
ROSBAG2_METADATA = "metadata.yaml"


@dataclass
class TopicInfo:
    """One channel of a bag: topic, schema, encoding, message count and what groundmap makes of it."""

    topic: str
    schema_name: str
    message_encoding: str
    count: int = 0
    kind: str | None = None  # "image", "pose" or None

    def to_dict(self) -> dict:
        return {"topic": self.topic, "type": self.schema_name, "encoding": self.message_encoding,
                "count": self.count, "kind": self.kind}


@dataclass
class RawMessage:
    topic: str
    log_time: int
    data: bytes


@dataclass
class Bag:
    """What a walk over a bag found, before any message is decoded.

    Attributes
    ----------
    path : Path
        The file or rosbag2 folder given.
    files : list of Path
        The ``.mcap`` files read, in order.
    profile : str
        The MCAP header's profile (``"ros2"`` for ROS 2 bags).
    topics : dict of str to TopicInfo
    metadata : dict of str to dict
        Metadata records by name.
    messages : list of RawMessage
        Messages of the image and pose topics, and of ``/tf_static`` (the camera's mount), in file order.
    damage : list of (Path, Damage)
        Unreadable stretches.
    complete : bool
        Every file was finished by its writer (footer present).
    file_roles : dict of str to str
        The role in each file's ``groundmap`` metadata record, by file name
        (a rosbag2 folder whose files disagree mixes sessions).
    """

    path: Path
    files: list[Path]
    profile: str = ""
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    metadata: dict[str, dict] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    damage: list[tuple[Path, Damage]] = field(default_factory=list)
    complete: bool = True
    orphans: int = 0  # messages whose channel record was lost
    file_roles: dict[str, str] = field(default_factory=dict)

    @property
    def lost_bytes(self) -> int:
        return sum(d.length for _, d in self.damage)


def _natural_key(path: Path):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def bag_files(path) -> list[Path]:
    """The ``.mcap`` files of a session: the file itself, or those of a rosbag2 folder.

    A folder is a rosbag2 bag only when it holds ``metadata.yaml``: a plain
    folder of recordings (a survey beside its queries) must not be read as
    one session.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.mcap"), key=_natural_key)
        if not (path / ROSBAG2_METADATA).is_file():
            if files:
                names = ", ".join(f.name for f in files)
                raise UserError(f"{path}: not a rosbag2 folder (no {ROSBAG2_METADATA}); it holds {names}: "
                                f"give one of them, e.g. {files[0]}")
            raise UserError(f"{path}: a folder without {ROSBAG2_METADATA} and no .mcap file; "
                            "give a .mcap file or a rosbag2 folder")
        if not files:
            other = sorted(p.name for p in path.iterdir() if p.suffix in (".db3", ".zstd", ".bag"))
            hint = (f" (found {', '.join(other)}: convert the bag to MCAP storage, e.g. "
                    "`rosbags-convert` or `ros2 bag convert`)") if other else ""
            raise UserError(f"{path}: folder holds no .mcap file{hint}")
        return files
    if not path.exists():
        raise UserError(f"{path}: no such file or folder")
    return [path]


def load_bag(path) -> Bag:
    """Walk every record of a bag and keep what a session needs.

    Parameters
    ----------
    path : path-like
        ``.mcap`` file or rosbag2 folder.

    Raises
    ------
    UserError
        File missing, empty or not MCAP.
    """
    bag = Bag(Path(path), bag_files(path))
    for file in bag.files:
        _walk_file(bag, file)
    return bag


def _walk_file(bag: Bag, file: Path) -> None:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    kinds: dict[int, object] = {}
    # Messages met before their channel (whose chunk was damaged) wait for the summary's copy of it.
    waiting: list[Message] = []

    def keep(message: Message) -> None:
        channel = channels[message.channel_id]
        bag.topics[channel.topic].count += 1
        if kinds[message.channel_id]:
            bag.messages.append(RawMessage(channel.topic, message.log_time, bytes(message.data)))

    with McapScan(file) as scan:
        for record in scan.records():
            if isinstance(record, Message):
                if record.channel_id in channels:
                    keep(record)
                else:
                    waiting.append(record)
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                if record.id in channels:
                    continue
                schema = schemas.get(record.schema_id)
                name = schema.name if schema is not None else ""
                channels[record.id] = record
                kinds[record.id] = kind_of(name) or (record.topic == TF_STATIC_TOPIC and name == TF_SCHEMA)
                bag.topics.setdefault(record.topic, TopicInfo(record.topic, name, record.message_encoding,
                                                              kind=kind_of(name)))
            elif isinstance(record, Metadata):
                bag.metadata.setdefault(record.name, dict(record.metadata))
                if record.name == METADATA_NAME:
                    bag.file_roles[file.name] = record.metadata.get("role", "")
            elif isinstance(record, Header):
                bag.profile = bag.profile or record.profile
        bag.damage.extend((file, d) for d in scan.damage)
        bag.complete = bag.complete and scan.complete
    for message in waiting:
        if message.channel_id in channels:
            keep(message)
        else:
            bag.orphans += 1


def mixed_roles(bag: Bag) -> str:
    """``""`` when the bag's files agree on their role, else a description such as ``a.mcap: survey, ...``."""
    if len(set(bag.file_roles.values())) < 2:
        return ""
    return ", ".join(f"{name}: {role or 'none'}" for name, role in bag.file_roles.items())
