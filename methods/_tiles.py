"""Maps in tiles on disk: 2-D arrays stored as fixed-size zarr chunks and read lazily.

A map of a large floor does not fit in memory as one array (a 10 m × 10 m
floor at 1.25 mm/px is 8000 × 8000 complex features, 0.5 GB, and its
searcher as much again). So a map file holds its mosaics as zarr arrays
chunked in :data:`TILE_PX` × :data:`TILE_PX` tiles, uncompressed (features
are noise-like and do not compress; an uncompressed chunk is one read), in a
zip archive (one file, as before; zarr's ``ZipStore``). :class:`TiledArray`
reads a region by the tiles under it, through a cache of decoded tiles
bounded in bytes (:class:`TileCache`, least recently used out first), so a
tracking locate touches only the tiles under its window and a process holds
at most the cache.

Why zarr (version 3): chunked n-dimensional arrays with a documented,
language-neutral format (zarr-specs v3: JSON metadata beside one object per
chunk), complex64 as a core data type, stores for a folder, a zip file or
an object store (a cluster reads the same map from S3 through
``FsspecStore``), and readers in Python, C++ (tensorstore), Rust (zarrs) and
Java. HDF5 holds chunks too but is one opaque file with a C library, awkward
for many readers at once; a folder of PNG/NPY tiles would need its own
index format.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from ..errors import UserError

#: Side (px) of a tile: 512 × 512 complex64 features are 2 MB, a read of ~1-2 ms; a 120×160 query
#: window lies in 1-4 of them.
TILE_PX = 512

#: Default bound of the decoded tiles a process keeps (bytes): ~128 feature tiles, 1/2 m² of floor.
CACHE_BYTES = 256 * 2 ** 20

#: Maps whose feature mosaic is larger than this (bytes) are built and read in tiles; smaller ones
#: whole (the default 2040×2122 map's features are 35 MB; a 10 m × 10 m floor's 0.5 GB).
LAZY_BYTES = 128 * 2 ** 20


@dataclass(frozen=True)
class Tiling:
    """How a map is tiled: the tile side, and above what feature size a map lives in tiles.

    A map build's option (``groundmap map build --tile-px``): the tiling
    changes how a map is stored and read, never its values (a mosaic composed
    in tiles is the one composed whole, bit for bit).

    Attributes
    ----------
    tile_px : int
        Side of a tile, in files written and in mosaics composed tile by tile.
    lazy_bytes : float
        Feature mosaics larger than this are composed into a tiled file while
        built (0: every map, to see a large map's code paths on a small one);
        smaller ones are held whole.
    """

    tile_px: int = TILE_PX
    lazy_bytes: float = LAZY_BYTES

    def __post_init__(self):
        if isinstance(self.tile_px, bool) or not isinstance(self.tile_px, int) or self.tile_px < 16:
            raise UserError(f"tile_px {self.tile_px!r} (map build --tile-px): need a whole number of pixels "
                            f"of at least 16 (default {TILE_PX})")
        if not self.lazy_bytes >= 0:
            raise UserError(f"lazy_bytes={self.lazy_bytes!r}: need a number of bytes >= 0")


class TileCache:
    """Decoded tiles of any number of arrays, at most ``max_bytes`` in all, least recently used out first.

    Thread-safe (the tracker's and a searcher's threads may share it).
    """

    def __init__(self, max_bytes: int = CACHE_BYTES):
        self.max_bytes = int(max_bytes)
        self.bytes = 0
        self.reads = 0          # tiles read from the store (misses), for tests and reports
        self._tiles: OrderedDict = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key, read):
        """The tile under ``key``; ``read()`` decodes it on a miss."""
        with self._lock:
            tile = self._tiles.get(key)
            if tile is not None:
                self._tiles.move_to_end(key)
                return tile
        tile = read()
        tile.setflags(write=False)
        with self._lock:
            if key not in self._tiles:
                self.reads += 1
                self._tiles[key] = tile
                self.bytes += tile.nbytes
                while self.bytes > self.max_bytes and len(self._tiles) > 1:
                    _, old = self._tiles.popitem(last=False)
                    self.bytes -= old.nbytes
        return tile

    def clear(self) -> None:
        with self._lock:
            self._tiles.clear()
            self.bytes = 0


class TiledArray:
    """A 2-D zarr array read lazily, tile by tile, through a :class:`TileCache`.

    Supports what a map's users do with a mosaic: ``shape``, ``dtype``,
    slicing with steps (``a[y0:y1, x0:x1:3]`` reads only the tiles under the
    region) and ``np.asarray(a)`` (the whole array: small maps, pictures).

    Pickling keeps the file's path and the array's name (a worker process
    opens the file again, with a cache of its own).

    Parameters
    ----------
    array : zarr.Array
        Two-dimensional, chunked in tiles.
    cache : TileCache
        Shared by all arrays of a map (keys hold ``name``).
    name : str
        The array's name in the file, and its key prefix in the cache.
    path : path-like
        The file (for pickling).
    """

    def __init__(self, array, cache: TileCache, name: str, path):
        if array.ndim != 2:
            raise ValueError(f"TiledArray: {name} has {array.ndim} dimensions, need 2")
        self._array, self.cache, self.name, self.path = array, cache, name, str(path)
        self.shape = tuple(int(n) for n in array.shape)
        self.dtype = np.dtype(array.dtype)
        self.tile = tuple(int(n) for n in array.chunks)
        self.ndim = 2
        self.scratch = None       # a build's scratch file is kept while this array is (TileCanvas)

    @property
    def nbytes(self) -> int:
        return self.shape[0] * self.shape[1] * self.dtype.itemsize

    def tile_grid(self) -> tuple[int, int]:
        """Tiles along y and x."""
        return tuple(-(-n // t) for n, t in zip(self.shape, self.tile))

    def read_tile(self, ty: int, tx: int) -> np.ndarray:
        """Tile (ty, tx), decoded (the last row and column of tiles are cut at the array's edge)."""
        th, tw = self.tile

        def read():
            return np.asarray(self._array[ty * th:(ty + 1) * th, tx * tw:(tx + 1) * tw])

        return self.cache.get((self.name, ty, tx), read)

    def region(self, y0: int, y1: int, x0: int, x1: int, *, cached: bool = True) -> np.ndarray:
        """``array[y0:y1, x0:x1]`` (clipped to the array) assembled from its tiles (``cached=False``:
        read straight from the store, the cache left as it is: a copy of the whole array)."""
        y0, x0 = max(y0, 0), max(x0, 0)
        y1, x1 = min(y1, self.shape[0]), min(x1, self.shape[1])
        out = np.empty((max(y1 - y0, 0), max(x1 - x0, 0)), self.dtype)
        if out.size == 0:
            return out
        if not cached:
            return np.asarray(self._array[y0:y1, x0:x1])
        th, tw = self.tile
        for ty in range(y0 // th, (y1 - 1) // th + 1):
            for tx in range(x0 // tw, (x1 - 1) // tw + 1):
                tile = self.read_tile(ty, tx)
                ty0, tx0 = ty * th, tx * tw
                sy0, sy1 = max(y0, ty0), min(y1, ty0 + tile.shape[0])
                sx0, sx1 = max(x0, tx0), min(x1, tx0 + tile.shape[1])
                out[sy0 - y0:sy1 - y0, sx0 - x0:sx1 - x0] = tile[sy0 - ty0:sy1 - ty0, sx0 - tx0:sx1 - tx0]
        return out

    def __getitem__(self, key) -> np.ndarray:
        if not isinstance(key, tuple):
            key = (key,)
        key = key + (slice(None),) * (2 - len(key))
        if len(key) != 2:
            raise IndexError(f"TiledArray {self.name}: too many indices {key!r}")
        parts, squeeze = [], []
        for k, n in zip(key, self.shape):
            if isinstance(k, (int, np.integer)):
                k = int(k) + n if k < 0 else int(k)
                if not 0 <= k < n:
                    raise IndexError(f"TiledArray {self.name}: index {k} out of range 0..{n - 1}")
                parts.append(slice(k, k + 1, 1))
                squeeze.append(True)
            elif isinstance(k, slice):
                parts.append(slice(*k.indices(n)))
                squeeze.append(False)
            else:
                raise IndexError(f"TiledArray {self.name}: only integers and slices, got {k!r}")
        (ys, xs) = parts
        if ys.step < 0 or xs.step < 0:
            return np.asarray(self)[key]
        if ys.step == xs.step == 1:
            out = self.region(ys.start, max(ys.stop, ys.start), xs.start, max(xs.stop, xs.start))
        else:
            out = self._strided(np.arange(ys.start, ys.stop, ys.step), np.arange(xs.start, xs.stop, xs.step))
        if squeeze[0] or squeeze[1]:
            out = out[0 if squeeze[0] else slice(None), 0 if squeeze[1] else slice(None)]
        return out

    def _strided(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """``array[rows][:, cols]`` for increasing rows and columns, read tile by tile (a strided look at
        a large map holds its tiles one at a time, not the region they span)."""
        out = np.empty((len(rows), len(cols)), self.dtype)
        th, tw = self.tile
        for ty in np.unique(rows // th):
            r = np.flatnonzero(rows // th == ty)
            for tx in np.unique(cols // tw):
                c = np.flatnonzero(cols // tw == tx)
                tile = self.read_tile(int(ty), int(tx))
                out[np.ix_(r, c)] = tile[np.ix_(rows[r] - ty * th, cols[c] - tx * tw)]
        return out

    def __array__(self, dtype=None, copy=None):
        whole = np.asarray(self._array[:])          # straight from the store: the cache keeps its tiles
        return whole if dtype is None else whole.astype(dtype, copy=False)

    def __reduce__(self):
        return _reopen, (self.path, self.name, self.cache.max_bytes)

    def __repr__(self) -> str:
        return f"TiledArray({self.name!r}, shape={self.shape}, dtype={self.dtype}, tile={self.tile})"


def write_store(path, attributes: dict, tiled: dict, whole: dict, *, tile_px: int = TILE_PX) -> None:
    """Write a zarr v3 group into the zip file ``path``: ``tiled`` 2-D arrays in tiles, ``whole`` in one chunk.

    ``attributes`` (JSON) become the group's attributes. The zip is stored
    uncompressed, so that every chunk is read by one seek. A
    :class:`TiledArray` is copied tile by tile (a large map is never held
    whole); the tiled arrays are stored in chunks of ``tile_px`` a side.
    """
    import zarr
    from zarr.storage import ZipStore

    store = ZipStore(path, mode="w")
    try:
        group = zarr.open_group(store, mode="w", attributes=attributes)
        for name, values in tiled.items():
            if not isinstance(values, TiledArray):
                values = np.asarray(values)
            array = group.create_array(name, shape=values.shape, dtype=values.dtype,
                                       chunks=(tile_px, tile_px), compressors=None, fill_value=0)
            if isinstance(values, TiledArray):
                for y in range(0, values.shape[0], tile_px):
                    for x in range(0, values.shape[1], tile_px):
                        block = values.region(y, y + tile_px, x, x + tile_px, cached=False)
                        if block.any():
                            array[y:y + block.shape[0], x:x + block.shape[1]] = block
            else:
                array[...] = values
        for name, values in whole.items():
            values = np.ascontiguousarray(values)
            chunks = tuple(max(n, 1) for n in values.shape)
            array = group.create_array(name, shape=values.shape, dtype=values.dtype, chunks=chunks,
                                       compressors=None, fill_value=0)
            if values.size:
                array[...] = values
    finally:
        store.close()


class TileCanvas:
    """2-D arrays a map build writes tile by tile: in memory for a small map, else in a scratch file.

    The build composes the mosaic one tile at a time (:mod:`methods.mosaic._compose_tiles`) and
    hands each tile to :meth:`write`; :meth:`finish` returns the arrays, whole (ndarray) when the
    first array's size is at most ``tiling.lazy_bytes``, else :class:`TiledArray` on a
    zarr zip in the temporary folder, removed once no array of it is left.

    Parameters
    ----------
    shape : (int, int)
        ``(height, width)`` of every array.
    dtypes : dict of str to dtype
        The arrays' names and dtypes; the first decides where they live.
    tiling : Tiling
        The tile side, and the size above which the arrays go to a file.
    """

    def __init__(self, shape: tuple[int, int], dtypes: dict, tiling: Tiling = Tiling()):
        self.shape, self.tile_px = tuple(int(n) for n in shape), tiling.tile_px
        first = np.dtype(next(iter(dtypes.values())))
        self.in_memory = self.shape[0] * self.shape[1] * first.itemsize <= tiling.lazy_bytes
        if self.in_memory:
            self._arrays = {name: np.zeros(self.shape, dtype) for name, dtype in dtypes.items()}
            return
        import zarr
        from zarr.storage import ZipStore

        handle, self.path = tempfile.mkstemp(prefix="groundmap-map-", suffix=".zarr.zip")
        os.close(handle)
        self._store = ZipStore(self.path, mode="w")
        group = zarr.open_group(self._store, mode="w")
        self._arrays = {name: group.create_array(name, shape=self.shape, dtype=dtype, compressors=None,
                                                 chunks=(self.tile_px, self.tile_px), fill_value=0)
                        for name, dtype in dtypes.items()}

    def write(self, name: str, y0: int, x0: int, tile: np.ndarray) -> None:
        """Put ``tile`` at ``(y0, x0)`` of array ``name`` (in a file: one whole tile, written once)."""
        self._arrays[name][y0:y0 + tile.shape[0], x0:x0 + tile.shape[1]] = tile

    def finish(self) -> dict:
        """The arrays: ndarrays in memory, or :class:`TiledArray` sharing one cache."""
        if self.in_memory:
            return self._arrays
        self._store.close()
        _, arrays, cache = open_store(self.path)
        out = {name: TiledArray(arrays[name], cache, name, self.path) for name in self._arrays}
        scratch = _Scratch()
        weakref.finalize(scratch, _remove, self.path)
        for array in out.values():
            array.scratch = scratch           # the file lives as long as one of its arrays
        return out


class _Scratch:
    """Kept by the arrays of a scratch file; when the last is gone, the file is removed."""


def _remove(path: str) -> None:
    with contextlib.suppress(OSError):
        os.unlink(path)


def open_store(path, *, cache: TileCache | None = None):
    """Open a file of :func:`write_store`: its attributes, ``{name: zarr.Array}`` and the cache.

    The zip stays open for lazy reads while the arrays are in use.
    """
    import zarr
    from zarr.storage import ZipStore

    store = ZipStore(path, mode="r")
    group = zarr.open_group(store, mode="r")
    arrays = {name: array for name, array in group.arrays()}
    return dict(group.attrs), arrays, cache or TileCache()


def _reopen(path: str, name: str, max_bytes: int) -> TiledArray:
    """A :class:`TiledArray` of ``name`` in the file ``path`` (unpickling), with its own cache."""
    _, arrays, cache = open_store(path, cache=TileCache(max_bytes))
    return TiledArray(arrays[name], cache, name, path)
