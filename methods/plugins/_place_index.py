"""Where on a large map might a query lie? ORB keypoints of the gray mosaic vote (a place index).

A whole-map Schwartz search costs FFTs of the whole (reduced) map, so its
time grows with the floor (7 ms at 6 m², 50 ms at 100 m² for the default
method). On a tiled map the global search is split in two: this index
proposes a few places, and the exact Schwartz search runs in a window
around each (reading only the tiles there); the best score wins. The vote
is the ORB method's first stage (:mod:`methods.plugins._orb`): keypoints of
the gray mosaic, Lowe's ratio test against the map's keypoints of the same
pyramid level, a Hough vote of every match for the query's centre.

The matching is a hash of sampled descriptor bits (:class:`HashedDescriptors`,
locality-sensitive hashing for Hamming distance), with buckets whose size
does not grow with the floor: a level of ``n`` keypoints is hashed on about
``log2(2n)`` bits, so its buckets are as full on any map and a lookup costs
a binary search and a few Hamming distances per table (FLANN's LSH tables,
of a fixed 16 bits, had a keypoint share its bucket with 13–26 others on a
10 m × 10 m floor and took 0.2 s a query). Buckets that still hold more
than :data:`MAX_BUCKET` keypoints (descriptors common on the floor, like
the stop words of a bag of words) are skipped. More bits make a true match
share a key less often; :func:`hash_tables` keeps enough tables for it
(up to ``lsh_tables``). When the vote misses the true place (a small crop has few
keypoints), the windows hold no true match and the answer is a wrong place
or none: docs/performance.md gives the shares.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ..mosaic._memory import return_freed_memory
from ._orb import MIN_VOTE_BIN_PX, Keypoints, OrbConfig, vote_centres, vote_peaks

#: The index's options: the ORB method's, with two votes enough for a peak (a window costs one
#: windowed search; a third vote is often missing on a small crop).
INDEX_CONFIG = OrbConfig(min_votes=2)

#: Keypoint arrays a map keeps for the index (``GroundMap.extras``).
EXTRAS = ("place_xy", "place_angle", "place_octave", "place_descriptors")

#: A key has about ``log2(n / BUCKET_KEYPOINTS)`` bits for a level of ``n`` keypoints: buckets as sparse
#: on any map (ORB's bits are correlated, so a bucket a keypoint sees holds ~10 times more).
BUCKET_KEYPOINTS = 0.5
#: Buckets holding more keypoints than this are skipped at lookup (descriptors common on the floor).
MAX_BUCKET = 16
#: Fewest and most bits a key samples (ORB descriptors have 256).
MIN_BITS, MAX_BITS = 10, 30
#: Hamming distance of a typical true match (of 256 bits; ORB on floor textures).
TRUE_MATCH_BITS = 40
#: Share of its hash tables a true match should share a key with the query in, at least on average.
TABLE_RECALL = 0.65
#: Number of set bits of every byte value.
POPCOUNT = np.unpackbits(np.arange(256, dtype=np.uint8)[:, None], axis=1).sum(axis=1).astype(np.uint16)

#: Side (px) of the blocks the map's keypoints are detected in (bounded memory), and their overlap:
#: a keypoint is kept by the block whose core holds it, with its whole patch at every pyramid level.
DETECT_BLOCK_PX = 2048
DETECT_OVERLAP_PX = 128


def _detector(config: OrbConfig, keypoints: int) -> cv2.ORB:
    return cv2.ORB_create(nfeatures=keypoints, scaleFactor=config.scale_factor, nlevels=config.levels,
                          edgeThreshold=config.patch_size, patchSize=config.patch_size,
                          fastThreshold=config.fast_threshold)


def detect(image: np.ndarray, config: OrbConfig, keypoints: int) -> Keypoints:
    """ORB keypoints of a uint8 image, its border reflected first so that keypoints near it count."""
    pad = config.patch_size
    padded = cv2.copyMakeBorder(image, pad, pad, pad, pad, cv2.BORDER_REFLECT)
    found, descriptors = _detector(config, keypoints).detectAndCompute(padded, None)
    if descriptors is None or not found:
        found, descriptors = (), np.zeros((0, 32), np.uint8)
    return Keypoints(xy=np.array([k.pt for k in found], np.float32).reshape(-1, 2) - pad,
                     angle=np.array([k.angle for k in found], np.float32),
                     octave=np.array([k.octave for k in found], np.int16), descriptors=descriptors)


def map_keypoints(gray, config: OrbConfig = INDEX_CONFIG) -> dict[str, np.ndarray]:
    """The index's keypoints of a gray mosaic (ndarray or tiled), detected block by block: ``EXTRAS``."""
    rows, cols = gray.shape
    parts = []
    for y in range(0, rows, DETECT_BLOCK_PX):
        for x in range(0, cols, DETECT_BLOCK_PX):
            y0, x0 = max(y - DETECT_OVERLAP_PX, 0), max(x - DETECT_OVERLAP_PX, 0)
            block = np.ascontiguousarray(gray[y0:y + DETECT_BLOCK_PX + DETECT_OVERLAP_PX,
                                              x0:x + DETECT_BLOCK_PX + DETECT_OVERLAP_PX])
            if not block.any():
                continue
            kp = detect(block, config, config.map_keypoints)
            xy = kp.xy + (x0, y0)
            core = ((xy[:, 0] >= x) & (xy[:, 0] < x + DETECT_BLOCK_PX)
                    & (xy[:, 1] >= y) & (xy[:, 1] < y + DETECT_BLOCK_PX))
            parts.append((xy[core], kp.angle[core], kp.octave[core], kp.descriptors[core]))
    return_freed_memory()
    if not parts:
        return {"place_xy": np.zeros((0, 2), np.float32), "place_angle": np.zeros(0, np.float32),
                "place_octave": np.zeros(0, np.int16), "place_descriptors": np.zeros((0, 32), np.uint8)}
    return {name: np.concatenate([p[k] for p in parts]) for k, name in enumerate(EXTRAS)}


def hash_bits(count: int) -> int:
    """Bits of a key for a level of ``count`` keypoints: buckets of about :data:`BUCKET_KEYPOINTS`."""
    return int(np.clip(round(math.log2(max(count, 1) / BUCKET_KEYPOINTS)), MIN_BITS, MAX_BITS))


def hash_tables(bits: int, *, most: int) -> int:
    """Tables for keys of ``bits`` bits: enough that a true match (:data:`TRUE_MATCH_BITS` apart) shares a
    key in at least one with probability :data:`TABLE_RECALL`, at most ``most``."""
    once = (1.0 - TRUE_MATCH_BITS / 256.0) ** bits
    return int(min(most, math.ceil(math.log(1.0 - TABLE_RECALL) / math.log(1.0 - once))))


class HashedDescriptors:
    """Binary descriptors of one pyramid level hashed on sampled bits: nearest neighbours by lookup.

    Parameters
    ----------
    descriptors : ndarray of uint8, shape (n, 32)
    tables : int
        Most hash tables (fewer when :func:`hash_tables` says fewer suffice).
    seed : int
        Seeds which bits every table samples.
    """

    def __init__(self, descriptors: np.ndarray, *, tables: int, seed: int):
        self.descriptors = np.ascontiguousarray(descriptors, np.uint8)
        count = len(self.descriptors)
        self.bits = hash_bits(count)
        rng = np.random.default_rng([seed, count])
        self.positions = np.stack([rng.choice(256, self.bits, replace=False)
                                   for _ in range(hash_tables(self.bits, most=tables))])
        keys = self.keys(self.descriptors)
        self.order = np.argsort(keys, axis=1, kind="stable").astype(np.int32)      # (tables, n)
        self.sorted_keys = np.take_along_axis(keys, self.order, axis=1)

    def keys(self, descriptors: np.ndarray) -> np.ndarray:
        """``(tables, n)`` uint32 keys of descriptors (in blocks: unpacked bits are 256 bytes a row)."""
        weights = np.zeros((256, len(self.positions)))      # float64: sums of up to 30 powers of 2, exact
        for t, positions in enumerate(self.positions):
            weights[positions, t] = 2.0 ** np.arange(self.bits)
        out = np.empty((len(self.positions), len(descriptors)), np.uint32)
        for start in range(0, len(descriptors), 65536):
            bits = np.unpackbits(descriptors[start:start + 65536], axis=1).astype(np.float64)
            out[:, start:start + 65536] = (bits @ weights).T
        return out

    def nearest_two(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """For each query descriptor with at least two candidates (keypoints sharing a key with it in
        some table): its index, the nearest candidate, and the nearest two's Hamming distances."""
        keys = self.keys(query)
        found = []
        for t in range(len(self.positions)):
            lo = np.searchsorted(self.sorted_keys[t], keys[t], "left")
            hi = np.searchsorted(self.sorted_keys[t], keys[t], "right")
            counts = hi - lo
            counts[counts > MAX_BUCKET] = 0          # a key many keypoints share tells little: skipped
            rows = np.repeat(np.arange(len(query)), counts)
            at = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts) + np.repeat(lo, counts)
            found.append(rows.astype(np.int64) * len(self.descriptors) + self.order[t, at])
        pairs = np.unique(np.concatenate(found)) if found else np.zeros(0, np.int64)
        rows, cands = np.divmod(pairs, len(self.descriptors))
        dist = POPCOUNT[np.bitwise_xor(query[rows], self.descriptors[cands])].sum(axis=1)
        ranked = np.lexsort((cands, dist, rows))
        rows, cands, dist = rows[ranked], cands[ranked], dist[ranked]
        first = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
        two = first[(first + 1 < len(rows)) & (rows[np.minimum(first + 1, len(rows) - 1)] == rows[first])]
        return rows[two], cands[two], dist[two], dist[two + 1]


class PlaceIndex:
    """Vote for the places a query may lie at, over a map's keypoints.

    Parameters
    ----------
    extras : dict
        The map's ``EXTRAS`` arrays (:func:`map_keypoints`).
    config : OrbConfig
        Detection, ratio test, hash tables (``lsh_tables``: the most per
        level) and vote options (the ORB method's).
    """

    def __init__(self, extras: dict, config: OrbConfig = INDEX_CONFIG):
        self.config = config
        self.keypoints = Keypoints(*(np.asarray(extras[name]) for name in EXTRAS))
        self._levels = {}
        for octave in np.unique(self.keypoints.octave):
            members = np.flatnonzero(self.keypoints.octave == octave)
            if len(members) >= 2:
                self._levels[int(octave)] = (members, HashedDescriptors(self.keypoints.descriptors[members],
                                                                   tables=config.lsh_tables, seed=config.seed))

    def matches(self, query: Keypoints) -> tuple[np.ndarray, np.ndarray]:
        """Ratio-test matches ``(query indices, map indices)``, level by level."""
        found_q, found_m = [], []
        for octave in np.unique(query.octave):
            if int(octave) not in self._levels:
                continue
            members, hashed = self._levels[int(octave)]
            rows = np.flatnonzero(query.octave == octave)
            q, m, best, second = hashed.nearest_two(query.descriptors[rows])
            keep = best < self.config.ratio * second
            found_q.append(rows[q[keep]])
            found_m.append(members[m[keep]])
        if not found_q:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(found_q).astype(np.int64), np.concatenate(found_m).astype(np.int64)

    def windows(self, gray: np.ndarray, *, peaks: int | None = None) -> list[tuple[float, float, float, float]]:
        """Inclusive windows ``(x0, y0, x1, y1)`` of top-left placements of the query ``gray``, best vote first.

        Each is centred on a vote peak, its half-width the vote bin (the
        error of a vote: ORB's angle error times the query's half diagonal).
        Empty when the query has too few matches to vote.
        """
        c = self.config
        image = np.clip(np.rint(gray), 0, 255).astype(np.uint8)
        query = detect(image, c, c.query_keypoints)
        if len(query) < c.min_votes:
            return []
        q, m = self.matches(query)
        if len(q) < c.min_votes:
            return []
        kp = self.keypoints
        h, w = image.shape
        centres = vote_centres(query.xy[q], query.angle[q], kp.xy[m], kp.angle[m], (h, w))
        bin_px = max(MIN_VOTE_BIN_PX, math.hypot(h, w) / 2.0 * math.sin(math.radians(c.angle_error_deg)))
        found = vote_peaks(centres, bin_px, peaks=peaks or c.vote_peaks, min_votes=c.min_votes)
        return [(x - (w - 1) / 2.0 - r, y - (h - 1) / 2.0 - r, x - (w - 1) / 2.0 + r, y - (h - 1) / 2.0 + r)
                for x, y, r in found]


class IndexProposal:
    """The place index as a locate pipeline's proposal (:class:`methods.locate._pipeline.Propose`): the
    windows of top-left placements around its vote peaks, inside the map, most votes first."""

    nothing = "the map's place index proposes no place for the query"

    def __init__(self, index: PlaceIndex):
        self.index = index

    def windows(self, query) -> list[tuple[int, int, int, int]]:
        (big_h, big_w), (h, w) = query.map_shape, query.gray.shape
        windows = []
        for x0, y0, x1, y1 in self.index.windows(query.gray):
            window = (max(0, math.floor(x0)), max(0, math.floor(y0)),
                      min(big_w - w, math.ceil(x1)), min(big_h - h, math.ceil(y1)))
            if window[0] <= window[2] and window[1] <= window[3]:
                windows.append(window)
        return windows
