"""A table of bad or unusual inputs walked through the ``groundmap`` command.

Each row must end with exit status 2 and exactly one line on stderr naming
the file or value, and must leave every file of the folder byte-identical
(no file replaced, none left half-written). The rows are the mistakes new
users made (outputs over inputs, numbers out of range, options that do not
fit together) and the earlier fuzz of the readers, in one place.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from groundmap.cli._main import main
from groundmap.datasets import SurveyPlan, read_session
from groundmap.datasets.synthetic import record_dataset
from support.paths import REPO

# Every numeric option, each with the values a slip of the keyboard gives: one line naming the value.
NUMERIC_OPTIONS = [
    "record synthetic --out {d}/new --floor-size-m",
    "record synthetic --out {d}/new --query-rotation-deg",
    "record synthetic --out {d}/new --query-scale-pct",
    "record synthetic --out {d}/new --columns",
    "record synthetic --out {d}/new --stops",
    "record synthetic --out {d}/new --offmap",
    "record synthetic --out {d}/new --jpeg-quality",
    "record images {d}/shots --out {d}/m.mcap --mm-per-px",
    "record images {d}/shots --mm-per-px 1 --out {d}/m.mcap --frames",
    "record images {d}/shots --mm-per-px 1 --out {d}/m.mcap --every",
    "record images {d}/shots --mm-per-px 1 --out {d}/m.mcap --column-step-mm",
    "record camera 0 --mm-per-px 1 --out {d}/c.mcap --width",
    "map build --survey {d}/survey.mcap --out {d}/new.gmap --mm-per-px",
    "locate --map {d}/floor.gmap {d}/query.png --near 10 10 --radius-px",
    "locate --map {d}/floor.gmap {d}/query.png --candidates",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --min-confidence",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --radius-px",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --playback-speed",
    "track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --port",
    "bench --survey {d}/survey.mcap --queries {d}/queries.mcap --out {d}/run --tolerance-mm",
    "bench --survey {d}/survey.mcap --queries {d}/queries.mcap --out {d}/run --workers",
    "speed --repeat",
    "tracking-table --floors parquet --out {d}/tt --seconds",
    "info {d}/survey.mcap --mm-per-px",
    "doctor {d}/survey.mcap --mm-per-px",
]
NUMBER_CASES = [(f"{option} {value}", f"{value!r}") for option in NUMERIC_OPTIONS
                for value in ("nan", "inf", "-inf", "abc", "1e999", "-7")]

# (argv with {d} for the folder, text stderr must contain)
CASES = [
    # an output that is an input, or exists
    ("map build --survey {d}/survey.mcap --out {d}/survey.mcap", "is the input"),
    ("map build --survey {d}/survey.mcap --out {d}/survey.mcap --force", "is the input"),
    ("map build --survey {d}/survey.mcap --out {d}/floor.gmap", "floor.gmap: exists; pass --force"),
    ("map build --survey {d}/survey.mcap --out {d}/data/floor.gmap", "preview {d}/data/floor.png: exists"),
    ("map build --survey {d}/survey.mcap --out {d}/data", "is a folder"),
    ("recover {d}/survey.mcap --out {d}/survey.mcap --force", "is the input"),
    ("recover {d}/junk.mcap --out {d}/survey.mcap", "survey.mcap: exists"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/queries.mcap --force", "is the input"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/floor.gmap --force", "is the input"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/survey.mcap", "survey.mcap: exists"),
    ("record images {d}/shots --mm-per-px 1.25 --out {d}/shots/shot_1.png --force", "is the input"),
    ("record images {d}/shots --mm-per-px 1.25 --poses {d}/poses.csv --out {d}/poses.csv --force", "is the input"),
    ("record images {d}/shots --mm-per-px 1.25 --out {d}/survey.mcap", "survey.mcap: exists"),
    ("record video {d}/clip.avi --mm-per-px 1.25 --out {d}/clip.avi --force", "is the input"),
    ("import hdground {d}/hd/database.txt --mm-per-px 0.2 --out {d}/hd/imgs/a.png --force", "is the input"),
    ("import hdground {d}/hd/query.test --mm-per-px 0.2 --out {d}/hd/imgs/b.png --force", "is the input"),
    ("import tum {d}/tumds --mm-per-px 0.1 --out {d}/tumds/groundtruth.txt --force", "is the input"),
    ("import tum {d}/tumds --mm-per-px 0.1 --out {d}/tumds/times.txt --force", "is the input"),
    ("import tum {d}/tumds --mm-per-px 0.1 --out {d}/tumds/rgb/0.png --force", "is the input"),
    ("import microgps {d}/hd --mm-per-px 0.2 --out {d}/hd/database.txt --force", "is the input"),
    ("import microgps {d}/mg --out {d}/mg/robot_camera_calibration.txt --force", "is the input"),   # read by itself
    ("import microgps {d}/hd --calibration {d}/mg/robot_camera_calibration.txt --out "
     "{d}/mg/robot_camera_calibration.txt --force", "is the input"),
    ("export {d}/survey.mcap --out {d} --force", "holds the input"),
    ("export {d}/survey.mcap --out {d}/notes.txt", "notes.txt: is a file"),
    ("record synthetic --out {d}/notes.txt", "notes.txt: is a file"),
    ("record synthetic --out {d}/data --columns 2 --stops 2", "already holds survey.mcap"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --out {d}/survey.mcap", "is the session"),
    ("import hdground {d}/notes.txt --mm-per-px 0.2 --out {d}/notes.txt --force", "is the input"),
    ("import tum {d}/nothing --mm-per-px 0.1 --out {d}/survey.mcap", "survey.mcap: exists"),
    # numbers out of range, or implying more memory than the machine has
    ("record synthetic --out {d}/new --floor-size-m 1e9", "--floor-size-m 1e+09: rendering the floor needs"),
    ("record synthetic --out {d}/new --floor-size-m 1e300", "--floor-size-m 1e+300"),
    ("record synthetic --out {d}/new --floor-size-m inf", "'inf' is not a finite number"),
    ("record synthetic --out {d}/new --columns 2 --stops 100000", "2x100000 survey needs about"),
    ("record synthetic --out {d}/new --queries 100000000", "needs about"),
    ("record synthetic --out {d}/new --path serpentine --length-m 1e12", "needs about"),
    ("record synthetic --out {d}/new --path serpentine --overlap 1", "--overlap 1"),
    ("record synthetic --out {d}/new --seed -1", "'-1' must be a whole number >= 0"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --tolerance-mm nan --out {d}/run", "'nan'"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --tolerance-mm 0 --out {d}/run", "'0' must be"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --mm-per-px -1 --out {d}/run", "'-1' must be"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --methods i20_ratio --set nope=1 --out {d}/run",
     "--set nope: no method of this run (i20_ratio) has a config field 'nope'"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --methods i20_ratio --set sigma1=abc --out {d}/run",
     "--set sigma1='abc': need a finite number"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --set sigma1 --out {d}/run", "write FIELD=VALUE"),
    # options that do not fit together: refused, never ignored
    ("record synthetic --out {d}/new --tracking-seconds 5", "--tracking-seconds: the tracking drive"),
    ("record synthetic --out {d}/new --path serpentine --tracking-seconds 5",
     "--tracking-seconds 5: too short for the drive's stop and kidnap; give at least 20"),
    ("record synthetic --out {d}/new --hard --path serpentine", "--hard: the hard query set"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --offmap {d}/queries.mcap --out {d}/run",
     "is on-map queries"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --offmap {d}/survey.mcap --out {d}/run",
     "is a survey"),
    ("record images {d}/shots --mm-per-px 1.25 --poses {d}/poses.csv --columns 2 --out {d}/m.mcap", "--columns"),
    ("record images {d}/shots --mm-per-px 1.25 --poses {d}/poses.csv --grid 3x3 --out {d}/m.mcap",
     "--grid 3x3: is 9 stops but"),
    ("record images {d}/shots --mm-per-px 1.25 --grid 2x2 --out {d}/m.mcap", "--grid: goes with --poses"),
    ("import hdground {d}/hd/database.txt --mm-per-px 0.2 --grid 3x3 --out {d}/n.mcap", "--grid 3x3"),
    ("import hdground {d}/hd/query.test --mm-per-px 0.2 --role survey --out {d}/n.mcap", "without poses"),
    ("import microgps {d}/hd --calibration {d}/nope.txt --mm-per-px 0.2 --out {d}/n.mcap",
     "nope.txt: no such calibration file"),
    # a scale is measured, never guessed
    ("record images {d}/shots --out {d}/m.mcap", "--mm-per-px: the scale of the camera is not known"),
    ("record video {d}/clip.avi --out {d}/v.mcap", "--mm-per-px: the scale"),
    ("record camera 0 --out {d}/c.mcap", "--mm-per-px: the scale"),
    ("import tum {d}/tumds --out {d}/n.mcap", "the scale is unknown; pass --mm-per-px"),
    # sessions that are not what the command needs
    ("map build --survey {d}/queries.mcap --out {d}/new.gmap", "'queries' session, not a survey"),
    ("map build --survey {d}/offmap.mcap --out {d}/new.gmap", "off-map query session"),
    ("map build --survey {d}/data --out {d}/new.gmap", "not a rosbag2 folder (no metadata.yaml)"),
    ("info {d}/data", "holds offmap.mcap, queries.mcap, survey.mcap"),
    ("doctor {d}/data", "not a rosbag2 folder"),
    ("info {d}/empty.mcap", "empty.mcap: not an MCAP file"),
    ("info {d}/junk.mcap", "junk.mcap: not an MCAP file"),
    ("doctor {d}/notes.txt", "notes.txt: not an MCAP file"),
    ("info {d}/missing.mcap", "missing.mcap: no such file"),
    ("info {d}/survey.mcap --image-topic /nope", "'/nope'"),
    ("doctor {d}/survey.mcap --pose-topic /nope", "'/nope'"),
    ("info {d}/survey.mcap --mm-per-px 0", "'0' must be a positive number"),
    # recording sources
    ("record video {d}/query.png --mm-per-px 1 --out {d}/v.mcap", "query.png: is a picture, not a video"),
    ("record video {d}/notes.txt --mm-per-px 1 --out {d}/v.mcap", "notes.txt"),
    ("record video {d}/missing.mp4 --mm-per-px 1 --out {d}/v.mcap", "missing.mp4: no such video file"),
    ("record images {d}/mixed --mm-per-px 1 --out {d}/m.mcap", "mixed size or depth"),
    ("record images {d}/depths --mm-per-px 1 --out {d}/m.mcap", "16-bit"),
    ("record images {d}/nothing --mm-per-px 1 --out {d}/m.mcap", "no image files found"),
    ("record images {d}/shots --mm-per-px 1 --poses {d}/notes.txt --out {d}/m.mcap", "notes.txt: needs a header"),
    ("record images {d}/shots --mm-per-px 1 --poses {d}/missing.csv --out {d}/m.mcap", "missing.csv: cannot read"),
    ("record camera 7 --mm-per-px 1 --out {d}/c.mcap", "camera 7: cannot open it"),
    ("record camera {d}/frame_%04d.png --api images --mm-per-px 1 --out {d}/c.mcap", "frame_%04d.png"),
    ("record synthetic --out {d}/new --columns 0", "'0' must be at least 1"),
    ("record synthetic --out {d}/new --floor marble", "'marble'"),
    ("record synthetic --out {d}/new --queries -3", "'-3' must be a whole number >= 0"),
    ("record synthetic --out {d}/new --jpeg-quality 0", "'0' must be a whole number from 1 to 100"),
    ("record images {d}/shots --mm-per-px 1 --jpeg-quality 500 --out {d}/m.mcap", "500"),
    # methods, maps and locating
    ("map build --survey {d}/survey.mcap --method sift --out {d}/new.gmap", "unknown method 'sift'"),
    ("map build --survey {d}/survey.mcap --set colour=red --out {d}/new.gmap", "no config field 'colour'"),
    ("map build --survey {d}/survey.mcap --set stop_search_px=wide --out {d}/new.gmap", "stop_search_px=wide"),
    ("map build --survey {d}/survey.mcap --mm-per-px -1 --out {d}/new.gmap", "'-1' must be a positive number"),
    ("map build --survey {d}/missing.mcap --out {d}/new.gmap", "missing.mcap: no such file"),
    ("locate --map {d}/floor.gmap {d}/query.png --near 10 10 --radius-px 0", "'0' must be a positive number"),
    ("locate --map {d}/floor.gmap {d}/query.png --near 10 10", "--near (or --near-px) and --radius-m (or --radius-px) go together"),
    ("locate --map {d}/floor.gmap {d}/query.png --near nan 10 --radius-px 5", "'nan' is not a finite number"),
    ("locate --map {d}/floor.gmap {d}/missing.png", "missing.png: no such image file"),
    ("locate --map {d}/floor.gmap {d}/notes.txt", "notes.txt: not a picture"),
    ("locate --map {d}/junk.mcap {d}/query.png", "junk.mcap"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --min-confidence 2", "'2' must lie in [0, 1]"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --method sift --out {d}/t.mcap", "sift"),
    # the benchmark and the rest
    ("bench --survey {d}/survey.mcap --out {d}/run", "--survey and --queries go together"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --methods sift --out {d}/run", "sift"),
    ("bench --survey {d}/survey.mcap --queries {d}/queries.mcap --crops 12 --out {d}/run", "12"),
    ("compare {d}/missing1 {d}/missing2", "missing1: no such run folder"),
    ("speed --queries {d}/queries.mcap", "--queries needs --survey"),
    ("bogus", "invalid choice: 'bogus'"),
    ("map", "the following arguments are required"),
    # every number checked before any work (nothing recorded first), in options and in matrix files
    ("speed --methods nope", "unknown method 'nope'"),
    ("speed --crops 0x0", "crop '0x0'"),
    ("speed --large --large-sides nan", "--large-sides nan: need positive sides"),
    ("speed --large --large-sides -5", "--large-sides -5"),
    ("tracking-table --floors parquet --seconds nan --out {d}/tt", "'nan' is not a finite number"),
    ("tracking-table --floors parquet --seconds inf --out {d}/tt", "'inf' is not a finite number"),
    ("tracking-table --floors parquet --seconds 1e9 --out {d}/tt", "--seconds 1e+09: at most 3600"),
    ("tracking-table --floors parquet --seconds 10 --out {d}/tt", "needs at least 40 s"),
    ("tracking-table --floors parquet --seconds -1 --out {d}/tt", "'-1' must be a positive number"),
    ("record synthetic --out {d}/new --query-scale-pct 100", "--query-scale-pct 100: at most 10"),
    ("record synthetic --out {d}/new --query-scale-pct 101", "--query-scale-pct 101: at most 10"),
    ("record synthetic --out {d}/new --query-scale-pct 150", "--query-scale-pct 150: at most 10"),
    ("record synthetic --out {d}/new --query-scale-pct 99", "--query-scale-pct 99: at most 10"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --live-view --port 99999", "TCP port"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/t.mcap --live-view --port -1", "TCP port"),
    ("bench --matrix {d}/tolerance-nan.toml --out {d}/run", "tolerance_mm = nan: must be a finite positive"),
    ("bench --matrix {d}/tolerance-inf.toml --out {d}/run", "tolerance_mm = inf"),
    ("bench --matrix {d}/tolerance-true.toml --out {d}/run", "tolerance_mm = True"),
    ("bench --matrix {d}/tolerance-neg.toml --out {d}/run", "tolerance_mm = -1"),
    ("bench --matrix {d}/scale-nan.toml --out {d}/run", "mm_per_px = nan"),
    # no invented data
    ("record images {d}/shots --mm-per-px 1.25 --role queries --out {d}/q.mcap", "no true pose to score a query"),
    ("bench --survey {d}/survey.mcap --queries {d}/survey.mcap --out {d}/run", "is the survey"),
    # outputs that cannot be written: refused before any work
    ("map build --survey {d}/survey.mcap --out {d}/notes.txt/floor.gmap", "a folder on its path is a file"),
    ("track --map {d}/floor.gmap {d}/queries.mcap --out {d}/notes.txt/t.mcap", "a folder on its path is a file"),
    ("export {d}/survey.mcap --out {d}/notes.txt/frames", "a folder on its path is a file"),
    ("record images {d}/shots --mm-per-px 1 --out {d}/notes.txt/s.mcap", "a folder on its path is a file"),
    ("record synthetic --out {d}/notes.txt/set", "a folder on its path is a file"),
    # pictures a search cannot place, and sessions cut short: say what is wrong, in the user's words
    ("locate --map {d}/floor.gmap {d}/flat.png", "flat.png: is one flat grey value (128), no texture"),
    ("locate --map {d}/floor.gmap {d}/tiny.png", "tiny.png: is 2×2 px, too small to search"),
    ("locate --map {d}/floor.gmap {d}/huge.png", "huge.png: is 8000×6000 px, larger than the map"),
    ("map build --method i20_ratio --survey {d}/cut.mcap --out {d}/new.gmap", "groundmap recover"),
    ("bench --survey {d}/cut.mcap --queries {d}/queries.mcap --methods i20_ratio --out {d}/run", "groundmap recover"),
    *NUMBER_CASES,
]


def _files(folder: Path) -> dict[str, str]:
    """Every file under ``folder`` by relative path, with the SHA-256 of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    """A user's folder: a tiny dataset, a map, pictures, and files that are not what they seem."""
    d = tmp_path_factory.mktemp("bad-inputs")
    written = record_dataset(d / "data", plan=SurveyPlan(columns=2, stops=3), offmap=5, sittings=1)
    for name in ("survey", "queries", "offmap"):
        shutil.copy(written[name], d / f"{name}.mcap")
    assert main(["map", "build", "--method", "i20_ratio", "--survey", str(d / "survey.mcap"),
                 "--out", str(d / "floor.gmap")]) == 0
    frames = [f.image for f in read_session(d / "queries.mcap").frames[:4]]
    cv2.imwrite(str(d / "query.png"), frames[0])
    (d / "shots").mkdir()
    for k, image in enumerate(frames):
        cv2.imwrite(str(d / "shots" / f"shot_{k}.png"), image)
    (d / "mixed").mkdir()
    cv2.imwrite(str(d / "mixed" / "a.png"), frames[0])
    cv2.imwrite(str(d / "mixed" / "b.png"), frames[1][:120, :160])
    (d / "depths").mkdir()
    cv2.imwrite(str(d / "depths" / "a.png"), frames[0])
    cv2.imwrite(str(d / "depths" / "b.png"), frames[1].astype(np.uint16) * 257)
    (d / "nothing").mkdir()
    video = cv2.VideoWriter(str(d / "clip.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, frames[0].shape[1::-1])
    for image in frames:
        video.write(image)
    video.release()
    (d / "poses.csv").write_text("file,x_m,y_m,yaw\n" + "".join(f"shot_{k}.png,{0.1 * k},0,0\n" for k in range(4)))
    _pose_lists(d, frames)
    (d / "notes.txt").write_text("not a session, a picture, a video or a CSV\n")
    _matrices(d)
    cv2.imwrite(str(d / "flat.png"), np.full((240, 320), 128, np.uint8))
    cv2.imwrite(str(d / "tiny.png"), np.zeros((2, 2), np.uint8))
    cv2.imwrite(str(d / "huge.png"), np.zeros((6000, 8000), np.uint8))
    survey = (d / "survey.mcap").read_bytes()
    (d / "cut.mcap").write_bytes(survey[:int(len(survey) * 0.75)])   # a recording killed half-way
    (d / "empty.mcap").write_bytes(b"")
    (d / "junk.mcap").write_bytes(np.random.default_rng(0).bytes(4000))
    return d


def _matrices(d: Path) -> None:
    """Matrix files with one number that is not a number a benchmark can use."""
    from groundmap.bench._matrix import default_matrix_path

    text = default_matrix_path().read_text()
    for name, value in (("tolerance-nan", "nan"), ("tolerance-inf", "inf"), ("tolerance-true", "true"),
                        ("tolerance-neg", "-1")):
        (d / f"{name}.toml").write_text(text.replace("tolerance_mm = 10", f"tolerance_mm = {value}"))
    datasets = text.index("[datasets.default]")
    (d / "scale-nan.toml").write_text(text[:datasets] + "[datasets.default]\nsurvey = 'survey.mcap'\n"
                                      "queries = 'queries.mcap'\nmm_per_px = nan\n")


def _pose_lists(d: Path, frames) -> None:
    """An HD Ground / Micro-GPS folder (posed database and a pose-less query list) and a TUM data root."""
    (d / "hd" / "imgs").mkdir(parents=True)
    for name, image in zip("ab", frames):
        cv2.imwrite(str(d / "hd" / "imgs" / f"{name}.png"), image)
    (d / "hd" / "database.txt").write_text("imgs/a.png\n1 0 0 0 1 0 0 0 1\nimgs/b.png\n1 0 40 0 1 0 0 0 1\n")
    (d / "hd" / "query.test").write_text("imgs/b.png\n")
    shutil.copytree(d / "hd", d / "mg")   # Micro-GPS's folder with its calibration beside the poses
    (d / "mg" / "robot_camera_calibration.txt").write_text("1 0 0\n0 1 0\n0.2\n")
    (d / "tumds" / "rgb").mkdir(parents=True)
    for k, image in enumerate(frames[:2]):
        cv2.imwrite(str(d / "tumds" / "rgb" / f"{k}.png"), image)
    (d / "tumds" / "image_names.txt").write_text("0.png\n1.png\n")
    (d / "tumds" / "times.txt").write_text("1.0\n2.0\n")
    (d / "tumds" / "groundtruth.txt").write_text("1.0 0 0 0 0 0 0 1\n2.0 0.01 0 0 0 0 0 1\n")


@pytest.mark.parametrize("argv, message", CASES, ids=[argv for argv, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_touches_nothing(folder, capfd, argv, message):
    before = _files(folder)
    capfd.readouterr()
    status = main(argv.format(d=folder).split())
    out, err = capfd.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    if "cut.mcap" in argv:   # a damaged file is also named in one warning
        lines = [line for line in lines if not line.startswith("groundmap: warning: ")]
    assert status == 2, f"exit {status}; stderr: {err}"
    assert len(lines) == 1, f"want one line on stderr, got:\n{err}"
    assert message.format(d=folder) in lines[0] and "Traceback" not in err
    assert _files(folder) == before, "a file was changed, removed or left behind"


def test_one_bad_picture_leaves_the_json_of_the_good_ones(folder, capfd):
    status = main(["locate", "--map", str(folder / "floor.gmap"), str(folder / "query.png"), str(folder / "tiny.png"),
                   "--json"])
    out, _ = capfd.readouterr()
    good, bad = json.loads(out)["results"]
    assert status == 2 and good["image"].endswith("query.png") and good["score"] > 0.5
    assert bad == {"image": str(folder / "tiny.png"), "error": bad["error"]} and "too small" in bad["error"]


def test_the_table_is_long_enough_and_the_readme_says_how_long():
    assert len(CASES) >= 250
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert f"walks {len(CASES)} bad inputs" in " ".join(readme.split())


def test_the_installed_command_prints_one_line_and_its_version(folder):
    """The real entry point: argparse mistakes are one line pointing at --help; --version answers."""
    command = Path(sys.executable).with_name("groundmap")
    done = subprocess.run([str(command), "record", "camera", "7", "--mm-per-px", "1", "--out", str(folder / "c.mcap")],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "[ WARN" not in done.stderr
    done = subprocess.run([str(command), "map", "build", "--survey"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert done.stderr.endswith("; see groundmap map build --help\n")
    done = subprocess.run([str(command), "--version"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("groundmap ")


def test_every_command_has_one_example_that_parses_and_one_vocabulary():
    import shlex

    from groundmap.cli._main import EXAMPLE, build_parser, leaf_commands

    parser = build_parser()
    commands = leaf_commands(parser)
    assert {"record synthetic", "map build", "locate", "track", "bench", "doctor"} <= set(commands)
    for path, command in commands.items():
        assert command.epilog and command.epilog.startswith(EXAMPLE), f"{path}: no example in --help"
        example = command.epilog[len(EXAMPLE):].strip().splitlines()[0].split("&&")[0]
        argv = shlex.split(example, comments=True)
        assert argv[0] == "groundmap" and " ".join(argv[1:]).startswith(path), (path, example)
        parser.parse_args(argv[1:])   # the example is valid for the parser
        options = {s for action in command._actions for s in action.option_strings}
        assert "--no-progress" not in options, f"{path}: --quiet is the one switch for progress bars"
        positional = [a.metavar or a.dest for a in command._actions if not a.option_strings]
        assert "path" not in positional and "source" not in positional, f"{path}: name a session SESSION"
