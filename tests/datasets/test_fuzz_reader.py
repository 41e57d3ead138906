"""Damaged input never crashes the session reader: a clean UserError or a valid subset of frames.

Two kinds of test: hypothesis properties (truncation, byte flips, garbage after
the magic, random message bytes into the decoders) and a deterministic fuzz
loop over three base files and many mutations, which counts its outcomes and
writes them to ``fuzz-outcomes.json`` in its tmp dir (and prints them; run
with ``-s`` to see). Every case runs under a time limit, so a hang fails too.
"""

from __future__ import annotations

import contextlib
import json
import math
import signal
import warnings
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType, Writer

from groundmap.cli._main import main
from groundmap.datasets import Pose, UserError, read_session, write_session
from groundmap.datasets import _mcap_io as mcap_io
from groundmap.datasets._doctor import diagnose
from groundmap.datasets._mcap_scan import MAGIC
from groundmap.datasets._message_decoding import MessageError, decode_compressed, decode_raw, typestore
from groundmap.datasets._recover import recover
from groundmap.datasets._ros_messages import DEFINITIONS
from support.mcap import (
    STEP,
    T0,
    cdr,
    foxglove_json,
    foxglove_pose,
    jpeg,
    planted_session,
    ros_compressed_image,
    ros_pose_stamped,
    ros_raw_image,
    texture,
    write_bag,
)

CASE_SECONDS = 10  # a case taking longer than this is a hang


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int):
    def on_alarm(signum, frame):
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


# ---------------------------------------------------------------- base files

def _our_session(path: Path) -> None:
    write_session(planted_session(12, height=24, width=32), path, chunk_size=4096)


def _foxglove_bag(path: Path) -> None:
    rng = np.random.default_rng(3)
    messages = []
    for k in range(8):
        stamp = T0 + k * STEP
        messages.append(("/cam", stamp, foxglove_json("foxglove.CompressedImage", stamp, format="jpeg",
                                                      data=jpeg(texture(rng, 24, 32)))))
        messages.append(("/pose", stamp, foxglove_json("foxglove.PoseInFrame", stamp,
                                                       pose=foxglove_pose(Pose(k * 0.1, 0, 0.2)))))
    write_bag(path, {"/cam": "foxglove.CompressedImage", "/pose": "foxglove.PoseInFrame"}, messages,
              metadata={"mm_per_px": "1.25", "role": "queries"}, chunk_size=3000)


def _raw_uncompressed_bag(path: Path) -> None:
    """Raw images, no compression and no CRCs: damage reaches the decoders unfiltered."""
    rng = np.random.default_rng(4)
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=2000, compression=CompressionType.NONE, enable_crcs=False)
        writer.start(profile="ros2", library="fuzz")
        ids = {}
        for topic, name in (("/img", "sensor_msgs/msg/Image"), ("/pose", "geometry_msgs/msg/PoseStamped")):
            sid = writer.register_schema(name, "ros2msg", DEFINITIONS[name].encode())
            ids[topic] = writer.register_channel(topic, "cdr", sid)
        for k in range(8):
            stamp = T0 + k * STEP
            writer.add_message(ids["/pose"], stamp, cdr("geometry_msgs/msg/PoseStamped",
                                                        ros_pose_stamped(stamp, Pose(k, 0))), stamp)
            writer.add_message(ids["/img"], stamp, cdr("sensor_msgs/msg/Image",
                                                       ros_raw_image(stamp, texture(rng, 12, 16), "bgr8")), stamp)
        writer.finish()

BASES = {"ours": (_our_session, True), "foxglove": (_foxglove_bag, True), "raw-nocrc": (_raw_uncompressed_bag, False)}


@pytest.fixture(scope="module")
def bases(tmp_path_factory) -> dict[str, tuple[bytes, dict, bool]]:
    """Each base file's bytes, its frames by stamp, and whether its chunks carry CRCs."""
    folder = tmp_path_factory.mktemp("fuzz-bases")
    out = {}
    for name, (build, crc) in BASES.items():
        build(folder / f"{name}.mcap")
        session = read_session(folder / f"{name}.mcap", mm_per_px=1.0)
        out[name] = ((folder / f"{name}.mcap").read_bytes(), {f.stamp_ns: f for f in session.frames}, crc)
    return out


# ---------------------------------------------------------------- outcome of one input

def _well_formed(session) -> bool:
    if session.mm_per_px is not None and not (math.isfinite(session.mm_per_px) and session.mm_per_px > 0):
        return False
    for i, frame in enumerate(session.frames):
        image = frame.image
        if frame.index != i or image.dtype != np.uint8 or image.size == 0 or image.ndim not in (2, 3):
            return False
        if frame.pose is not None and not all(map(math.isfinite, (frame.pose.x_m, frame.pose.y_m, frame.pose.yaw))):
            return False
    return len(session.frames) > 0


def _subset_of(session, originals: dict) -> bool:
    for frame in session.frames:
        want = originals.get(frame.stamp_ns)
        if want is None or not np.array_equal(frame.image, want.image):
            return False
        if frame.pose is not None and frame.pose != want.pose:
            return False
    return True


def outcome(path: Path, originals: dict | None, checked: bool) -> str:
    """``clean error``, ``valid subset`` or ``other: ...`` for reading ``path``.

    ``originals`` are the base file's frames; with CRC-checked chunks every
    frame read must be one of them, bit for bit. Without CRCs damage can
    change pixels undetectably, so only well-formedness is required.
    """
    try:
        with time_limit(CASE_SECONDS), warnings.catch_warnings():
            warnings.simplefilter("ignore")
            session = read_session(path, mm_per_px=None if checked else 1.0)
    except UserError as exc:
        text = str(exc)
        if "\n" in text or str(path.name) not in text:
            return f"other: error message not one line naming the file: {text!r}"
        return "clean error"
    except Exception as exc:  # noqa: BLE001 - that is what this test looks for
        return f"other: {type(exc).__name__}: {exc}"
    if not _well_formed(session):
        return "other: malformed session"
    if checked and originals is not None and not _subset_of(session, originals):
        return "other: frames that were not in the file"
    return "valid subset"


# ---------------------------------------------------------------- hypothesis properties

_SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@_SETTINGS
@given(fraction=st.floats(0, 1))
def test_any_truncation_is_a_clean_error_or_a_valid_subset(bases, tmp_path, fraction):
    data, originals, crc = bases["ours"]
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[: int(len(data) * fraction)])
    assert outcome(path, originals, crc) in ("clean error", "valid subset")


@_SETTINGS
@given(flips=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=6),
       base=st.sampled_from(sorted(BASES)))
def test_any_byte_flips_are_a_clean_error_or_a_valid_subset(bases, tmp_path, flips, base):
    data, originals, crc = bases[base]
    damaged = bytearray(data)
    for where, mask in flips:
        damaged[int(where * len(data))] ^= mask
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(damaged))
    assert outcome(path, originals, crc) in ("clean error", "valid subset")


@_SETTINGS
@given(garbage=st.binary(max_size=3000))
def test_garbage_after_the_magic_is_a_clean_error(tmp_path, garbage):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(MAGIC + garbage)
    assert outcome(path, None, True) == "clean error"


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=400), width=st.integers(-5, 200_000), height=st.integers(-5, 200_000),
       step=st.integers(0, 3000), encoding=st.sampled_from(["mono8", "rgb8", "bgr8", "mono16", "bgra8", "yuv422", ""]),
       bigendian=st.booleans())
def test_raw_image_decoder_fails_only_with_message_error(data, width, height, step, encoding, bigendian):
    try:
        image = decode_raw(data, width, height, encoding, step, bigendian)
    except MessageError:
        return
    assert image.dtype == np.uint8 and image.shape[:2] == (height, width)


@settings(max_examples=150, deadline=None)
@given(data=st.binary(max_size=600), prefix=st.sampled_from([b"", b"\xff\xd8\xff\xe0", b"\x89PNG\r\n\x1a\n"]))
def test_compressed_image_decoder_fails_only_with_message_error(data, prefix):
    try:
        image = decode_compressed(prefix + data)
    except MessageError:
        return
    assert image.dtype == np.uint8 and image.size > 0


# ---------------------------------------------------------------- deterministic fuzz loop

def _mutations(data: bytes, rng: np.random.Generator):
    """(kind, damaged bytes) pairs: truncations, flips, overwritten spans, insertions, duplications."""
    n = len(data)
    for _ in range(30):
        yield "truncate", data[: int(rng.integers(0, n))]
    for _ in range(45):
        damaged = bytearray(data)
        for where in rng.integers(0, n, size=int(rng.integers(1, 20))):
            damaged[where] ^= int(rng.integers(1, 256))
        yield "flip bytes", bytes(damaged)
    for _ in range(15):
        start = int(rng.integers(8, n))
        length = int(rng.integers(1, 600))
        filler = bytes(length) if rng.random() < 0.5 else rng.bytes(length)
        yield "overwrite span", data[:start] + filler + data[start + length:]
    for _ in range(10):
        start = int(rng.integers(8, n))
        yield "insert bytes", data[:start] + rng.bytes(int(rng.integers(1, 300))) + data[start:]
    for _ in range(6):
        a, b = sorted(int(x) for x in rng.integers(8, n, size=2))
        yield "duplicate span", data[:b] + data[a:b] + data[b:]
    yield "empty", b""
    yield "magic only", MAGIC
    yield "random bytes", rng.bytes(int(rng.integers(1, 5000)))


def _message_cases(folder: Path, rng: np.random.Generator):
    """Bags whose records are fine but whose messages are not: wrong schemas, empty and huge messages."""
    good = [(T0 + k * STEP, jpeg(texture(rng, 24, 32))) for k in range(4)]

    def bag(name, topics, messages):
        path = folder / f"{name}.mcap"
        write_bag(path, topics, messages)
        return name, path

    img, pose = "sensor_msgs/msg/CompressedImage", "geometry_msgs/msg/PoseStamped"
    posed = [("/pose", s, cdr(pose, ros_pose_stamped(s, Pose(i, 0)))) for i, (s, _) in enumerate(good)]
    images = [("/cam", s, cdr(img, ros_compressed_image(s, d))) for s, d in good]
    yield bag("wrong schema: poses named as images", {"/cam": img, "/pose": img}, images + posed)
    yield bag("wrong schema: images named as poses", {"/cam": pose, "/pose": pose}, images + posed)
    yield bag("wrong schema: raw image named compressed", {"/cam": img, "/pose": pose},
              [("/cam", s, cdr("sensor_msgs/msg/Image", ros_raw_image(s, texture(rng, 8, 8), "bgr8")))
               for s, _ in good] + posed)
    yield bag("unknown schema only", {"/x": "custom_msgs/msg/Thing"}, [("/x", T0, b"\x00\x01\x00\x00abcd")])
    yield bag("empty messages", {"/cam": img, "/pose": pose},
              [("/cam", s, b"") for s, _ in good] + [("/pose", s, b"") for s, _ in good])
    yield bag("some empty messages", {"/cam": img, "/pose": pose},
              images[:2] + [("/cam", good[2][0], b"")] + posed)
    huge = rng.bytes(6_000_000)
    yield bag("huge garbage image", {"/cam": img, "/pose": pose},
              [("/cam", good[0][0], cdr(img, ros_compressed_image(good[0][0], huge)))] + images[1:] + posed)
    yield bag("huge claimed raw size", {"/cam": "sensor_msgs/msg/Image", "/pose": pose},
              [("/cam", s, _claimed_size_image(s, rng)) for s, _ in good] + posed)
    yield bag("huge CDR length field", {"/cam": img, "/pose": pose},
              [("/cam", s, b"\x00\x01\x00\x00" + b"\xff" * 12) for s, _ in good] + posed)


def _claimed_size_image(stamp: int, rng: np.random.Generator) -> bytes:
    """A raw image whose header claims 90000×90000 pixels but carries 64 bytes."""
    msg = ros_raw_image(stamp, texture(rng, 8, 8, gray=True), "mono8")
    types = typestore().types
    claimed = types["sensor_msgs/msg/Image"](header=msg.header, height=90000, width=90000, encoding="mono8",
                                             is_bigendian=0, step=90000, data=msg.data)
    return cdr("sensor_msgs/msg/Image", claimed)


def _commands_never_crash(path: Path, out: Path) -> str | None:
    """``info``/``doctor``/``recover`` on a damaged file: exit 0, 1 or 2, or a UserError; never anything else."""
    try:
        with time_limit(CASE_SECONDS), warnings.catch_warnings(), \
                contextlib.redirect_stdout(None), contextlib.redirect_stderr(None):
            warnings.simplefilter("ignore")
            if main(["info", str(path), "--json"]) not in (0, 2):
                return "info exit status"
            try:
                diagnose(path)
            except UserError:
                pass
            try:
                recover(path, out)
            except UserError:
                return None
            if out.exists():
                mcap_io.read_session(out, mm_per_px=1.0, require_poses=False)
    except UserError:
        return None
    except Exception as exc:  # noqa: BLE001
        return f"{type(exc).__name__}: {exc}"
    return None


def test_fuzz_loop_over_the_reader(bases, tmp_path):
    rng = np.random.default_rng(2024)
    counts: Counter = Counter()
    by_kind: dict[str, Counter] = {}
    failures = []
    case = 0
    for name, (data, originals, crc) in bases.items():
        for kind, damaged in _mutations(data, rng):
            case += 1
            path = tmp_path / f"case{case}.mcap"
            path.write_bytes(damaged)
            result = outcome(path, originals, crc)
            if case % 5 == 0 and not result.startswith("other"):
                problem = _commands_never_crash(path, tmp_path / f"case{case}-recovered.mcap")
                if problem:
                    result = f"other: command crashed: {problem}"
            counts[result.split(":")[0]] += 1
            by_kind.setdefault(kind, Counter())[result.split(":")[0]] += 1
            if result.startswith("other"):
                failures.append((name, kind, case, result))
            path.unlink()
    for kind, path in _message_cases(tmp_path, rng):
        result = outcome(path, None, False)
        counts[result.split(":")[0]] += 1
        by_kind.setdefault(kind, Counter())[result.split(":")[0]] += 1
        if result.startswith("other"):
            failures.append(("messages", kind, 0, result))
    summary = {"cases": sum(counts.values()), "outcomes": dict(counts),
               "by_mutation": {k: dict(v) for k, v in by_kind.items()}, "failures": failures}
    (tmp_path / "fuzz-outcomes.json").write_text(json.dumps(summary, indent=1))
    print(f"\nfuzz reader: {summary['cases']} damaged inputs -> {dict(counts)}")
    assert not failures, failures[:5]
    assert counts["valid subset"] > 0 and counts["clean error"] > 0
