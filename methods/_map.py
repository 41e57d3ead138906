"""GroundMap: a mosaic of the survey in one method's features, saved as one file.

Format version 2 (this one writes it) is a zip of a zarr v3 group: the
feature and gray mosaics in tiles (:mod:`methods._tiles`), the placements,
poses and extras as whole arrays, the header as the group's attributes.
A map larger than :data:`LAZY_BYTES` is built into tiles and read lazily,
tile by tile; a smaller one whole, as before. Version 1 files (a zip of ``.npy`` arrays and
``header.json``) still load; ``groundmap map convert OLD NEW`` rewrites one
as version 2.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..datasets._atomic import atomic_path
from ..errors import UserError
from ._tiles import LAZY_BYTES, TILE_PX, TiledArray, open_store, write_store

FORMAT = "groundmap-map"
FORMAT_VERSION = 2
#: Versions :meth:`GroundMap.load` reads (1: ``.npy`` arrays and ``header.json`` in a zip).
READABLE_VERSIONS = (1, 2)

__all__ = ["FORMAT", "FORMAT_VERSION", "LAZY_BYTES", "GroundMap", "fit_similarity"]


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Least-squares similarity ``dst ≈ s·R·src + t`` (Umeyama), as a 2×3 matrix.

    Parameters
    ----------
    src, dst : ndarray, shape (N, 2)
        Corresponding points; rows with NaN are ignored. Needs N ≥ 2.
    """
    ok = ~(np.isnan(src).any(axis=1) | np.isnan(dst).any(axis=1))
    src, dst = np.asarray(src, float)[ok], np.asarray(dst, float)[ok]
    if len(src) < 2:
        raise UserError("cannot relate map pixels to the floor: fewer than two survey frames have poses")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    cov = b.T @ a / len(src)
    u, sig, vt = np.linalg.svd(cov)
    d = np.sign(np.linalg.det(u @ vt)) or 1.0
    sign = np.diag([1.0, d])
    rot = u @ sign @ vt
    var = (a ** 2).sum() / len(src)
    scale = float(np.trace(np.diag(sig) @ sign) / var) if var > 0 else 1.0
    t = mu_d - scale * rot @ mu_s
    return np.hstack([scale * rot, t[:, None]])


@dataclass
class GroundMap:
    """A ground map built by one method.

    Attributes
    ----------
    features : ndarray
        The feature mosaic the method matches against (float32 or complex64,
        H×W).
    gray : ndarray
        uint8 H×W gray mosaic for people to look at.
    placements : ndarray, shape (N, 3)
        Map-pixel position of every survey frame's centre and its yaw in the
        map (radians), in survey order. NaN rows for frames left out.
    frame_poses : ndarray, shape (N, 3)
        The survey's recorded poses ``x_m, y_m, yaw`` (NaN where missing).
    frame_size : tuple of int
        ``(height, width)`` of the survey frames.
    mm_per_px : float
        Scale of the map (the survey's).
    method : str
        Name of the method that built the map.
    config : dict
        That method's configuration (JSON-serialisable).
    extras : dict of str to ndarray
        Method-specific arrays saved with the map (e.g. ORB keypoints).
    meta : dict
        JSON-serialisable facts (build seconds, survey plan, mosaic report).
    tile_px : int
        Side of the tiles :meth:`save` stores the mosaics in: the build's
        (:class:`methods._tiles.Tiling`), or that of the file it was read from.
    cache : dict
        Per-process precomputations (spectra, energy sums); never saved.
    """

    features: np.ndarray
    gray: np.ndarray
    placements: np.ndarray
    frame_poses: np.ndarray
    frame_size: tuple[int, int]
    mm_per_px: float
    method: str
    config: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)
    tile_px: int = TILE_PX
    cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def shape(self) -> tuple[int, int]:
        return self.gray.shape[:2]

    def floor_transform(self) -> np.ndarray:
        """2×3 similarity from map pixels to floor metres, fitted from placements to poses."""
        if "floor_transform" not in self.cache:
            self.cache["floor_transform"] = fit_similarity(self.placements[:, :2], self.frame_poses[:, :2])
        return self.cache["floor_transform"]

    def to_floor(self, x_px: float, y_px: float) -> tuple[float, float]:
        """Floor position (m) of a map pixel, through :meth:`floor_transform`."""
        m = self.floor_transform()
        return (float(m[0, 0] * x_px + m[0, 1] * y_px + m[0, 2]),
                float(m[1, 0] * x_px + m[1, 1] * y_px + m[1, 2]))

    def is_tiled(self) -> bool:
        """Whether the features are read lazily from tiles (a large map loaded from a file)."""
        return isinstance(self.features, TiledArray)

    def save(self, path: str | Path) -> None:
        """Write the map to one file (format version 2: a zip of a zarr group in tiles), atomically."""
        header = {"format": FORMAT, "version": FORMAT_VERSION, "method": self.method,
                  "config": self.config, "mm_per_px": self.mm_per_px,
                  "frame_size": list(self.frame_size), "meta": self.meta,
                  "extras": sorted(self.extras)}
        whole = {"placements": self.placements, "frame_poses": self.frame_poses,
                 **{f"extra_{k}": v for k, v in self.extras.items()}}
        with atomic_path(path) as tmp:
            write_store(tmp, json.loads(json.dumps(header)), {"features": self.features, "gray": self.gray}, whole,
                        tile_px=self.tile_px)

    @classmethod
    def load(cls, path: str | Path, *, lazy_bytes: float = LAZY_BYTES) -> "GroundMap":
        """Read a map written by :meth:`save` (or a version 1 file); a foreign, truncated or newer
        file is a UserError. Features larger than ``lazy_bytes`` stay on disk, read tile by tile."""
        path = Path(path)
        try:
            with zipfile.ZipFile(path) as zf:
                names = set(zf.namelist())
                if "header.json" in names:
                    return cls._load_version_1(path, zf)
        except FileNotFoundError as exc:
            raise UserError(f"{path}: no such map file") from exc
        except UserError:
            raise
        except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError) as exc:
            raise UserError(f"{path}: not a readable groundmap map file ({exc}); rebuild it") from exc
        if "zarr.json" not in names:
            raise UserError(f"{path}: not a groundmap map file (neither header.json nor zarr.json inside)")
        try:
            header, arrays, cache = open_store(path)
        except (ValueError, OSError, KeyError) as exc:
            raise UserError(f"{path}: not a readable groundmap map file ({exc}); rebuild it") from exc
        _check_header(path, header)
        _read_options(header)
        try:
            features = arrays["features"]
            if features.nbytes > lazy_bytes:
                features = TiledArray(features, cache, "features", path)
                gray = TiledArray(arrays["gray"], cache, "gray", path)
            else:
                features, gray = np.asarray(features[...]), np.asarray(arrays["gray"][...])
            small = {name: np.asarray(arrays[name][...]) for name in
                     ("placements", "frame_poses", *(f"extra_{k}" for k in header["extras"]))}
            gmap = cls(features=features, gray=gray, placements=small["placements"],
                       frame_poses=small["frame_poses"], frame_size=tuple(header["frame_size"]),
                       mm_per_px=float(header["mm_per_px"]), method=header["method"], config=header["config"],
                       extras={k: small[f"extra_{k}"] for k in header["extras"]}, meta=header["meta"],
                       tile_px=int(arrays["features"].chunks[0]))
        except KeyError as exc:
            raise UserError(f"{path}: map file lacks {exc}; it is damaged, rebuild it") from exc
        return gmap

    @classmethod
    def _load_version_1(cls, path: Path, zf: zipfile.ZipFile) -> "GroundMap":
        """A version 1 file: ``header.json`` and ``.npy`` arrays, read whole."""
        header = json.loads(zf.read("header.json"))
        _check_header(path, header)
        _read_options(header)
        arrays = {n[:-4]: np.load(io.BytesIO(zf.read(n)), allow_pickle=False)
                  for n in zf.namelist() if n.endswith(".npy")}
        try:
            extras = {k: arrays[f"extra_{k}"] for k in header["extras"]}
            return cls(features=arrays["features"], gray=arrays["gray"],
                       placements=arrays["placements"], frame_poses=arrays["frame_poses"],
                       frame_size=tuple(header["frame_size"]), mm_per_px=float(header["mm_per_px"]),
                       method=header["method"], config=header["config"], extras=extras,
                       meta=header["meta"])
        except KeyError as exc:
            raise UserError(f"{path}: map file lacks {exc}; it is damaged, rebuild it") from exc


def _read_options(header: dict) -> None:
    """Keep of the saved options those the map's method reads (:func:`methods._registry.saved_options`)."""
    from ._registry import saved_options

    if isinstance(header.get("config"), dict):
        header["config"] = saved_options(header["method"], header["config"])


def _check_header(path: Path, header: dict) -> None:
    """A UserError unless ``header`` is a groundmap map's of a version this code reads."""
    if header.get("format") != FORMAT:
        raise UserError(f"{path}: not a groundmap map file (format {header.get('format')!r})")
    version = header.get("version")
    if version not in READABLE_VERSIONS:
        raise UserError(f"{path}: map format version {version} is not one of {READABLE_VERSIONS}; "
                        "update groundmap or rebuild the map with `groundmap map build`")
