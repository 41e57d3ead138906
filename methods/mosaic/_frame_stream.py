"""Survey pairs registered as a stream: a frame's features exist only while its pairs are registered.

Keeping every frame's features for the pairs costs 0.6 MB a frame in complex
features (1.5 GB for the 2,520 frames of a 10 m × 10 m floor). Here the
pairs are registered in chunks in the order of their later frame; a frame
is prepared (gray, features, mask) when a chunk first needs it and dropped
once its last pair is registered, so with the survey's frames in path or
column order only about two lanes' frames are held. Answers come back in
the pairs' own order, the same as registering all at once (a registration
is a pure function of its two frames).
"""

from __future__ import annotations

import concurrent.futures
from collections import Counter
from typing import Callable, NamedTuple

import numpy as np
from tqdm import tqdm

from ..._parallel import thread_budget
from ._memory import return_freed_memory
from ._pair_pool import map_pairs

#: Pairs registered per chunk: enough for every thread (and cluster worker) to stay busy.
CHUNK_PAIRS = 256


class Prepared(NamedTuple):
    """What registering a frame's pairs needs: its features and the mask of its usable pixels."""

    features: np.ndarray
    mask: np.ndarray


class PreparedFrames:
    """Frames prepared on first use (in threads) and kept until :meth:`drop`.

    Parameters
    ----------
    prepare : callable
        ``prepare(frame) -> Prepared``.
    """

    def __init__(self, prepare: Callable[[int], Prepared]):
        self._prepare = prepare
        self._kept: dict[int, Prepared] = {}
        self.peak_kept = 0        # most frames held at once (for tests and reports)

    def ensure(self, frames) -> None:
        """Prepare the frames not held yet."""
        new = sorted(set(frames) - self._kept.keys())
        with concurrent.futures.ThreadPoolExecutor(thread_budget()) as threads:
            self._kept.update(zip(new, threads.map(self._prepare, new)))
        self.peak_kept = max(self.peak_kept, len(self._kept))

    def __getitem__(self, frame: int) -> Prepared:
        return self._kept[frame]

    def drop(self, frame: int) -> None:
        self._kept.pop(frame, None)


def register_streamed(pairs: list, frames: PreparedFrames, register: Callable, options: dict, *,
                      desc: str, chunk: int = CHUNK_PAIRS, scheduler: str | None = None) -> list:
    """``register`` of every pair (:func:`._pair_pool.map_pairs`), its frames prepared as needed and
    dropped after their last pair; the answers in the order of ``pairs``.

    Parameters
    ----------
    pairs : list of :class:`._survey_pairs.Pair`
    frames : PreparedFrames
    register : callable
        As :func:`._pair_registration.register_pair`.
    options : dict
        Keyword options of every registration (``score``, ``min_overlap``).
    desc : str
        Progress bar label.
    chunk : int
        Pairs per chunk.
    scheduler : str, optional
        Address of the Dask scheduler to register on (None: threads of this process).
    """
    order = sorted(range(len(pairs)), key=lambda k: (max(pairs[k].a, pairs[k].b), min(pairs[k].a, pairs[k].b), k))
    left = Counter(frame for p in pairs for frame in (p.a, p.b))
    answers = [None] * len(pairs)
    with tqdm(total=len(pairs), desc=desc, unit="pair", leave=False, disable=None) as bar:
        for start in range(0, len(order), chunk):
            part = [pairs[k] for k in order[start:start + chunk]]
            needed = sorted({frame for p in part for frame in (p.a, p.b)})
            frames.ensure(needed)
            found = map_pairs(register, [(p.a, p.b, p.nominal, p.search_px) for p in part],
                              {f: frames[f].features for f in needed}, {f: frames[f].mask for f in needed},
                              options, desc=desc, bar=bar, scheduler=scheduler)
            for k, answer in zip(order[start:start + chunk], found):
                answers[k] = answer
            for p in part:
                for frame in (p.a, p.b):
                    left[frame] -= 1
                    if not left[frame]:
                        frames.drop(frame)
    return_freed_memory()
    return answers
