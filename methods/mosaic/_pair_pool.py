"""Where a mosaic's pair registrations run: threads of this process, or a Dask cluster.

A survey of thousands of frames has thousands of overlapping pairs (3,800 on
the 10 m × 10 m floor), each registered on its own: work to spread over a
cluster. ``groundmap map build --scheduler tcp://HOST:PORT`` (or a program,
``MosaicRun(scheduler=address)``, ``method.build_map(survey,
scheduler=address)``) sends them to the Dask scheduler there:
each call's frames go to the workers once (``Client.scatter``; the mosaic
calls it per chunk of pairs, :mod:`._frame_stream`), each pair is one task
on the two frames' futures, and the answers come back in pair order, the
same as in this process (a registration is a pure function of
its two frames and options). Without a scheduler the pairs are shared among
this process's threads (a registration's FFTs release the GIL).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import uuid
from typing import Callable

from tqdm import tqdm

from ..._parallel import scheduler_client, thread_budget


def map_pairs(register: Callable, pairs: list[tuple], feats: dict, mask, options: dict, *, desc: str,
              bar: tqdm | None = None, scheduler: str | None = None) -> list:
    """``register(feats[a], feats[b], nominal, search_px, mask_a=, mask_b=, **options)`` for each
    ``(a, b, nominal, search_px)``; ``mask`` is every frame's mask, or a dict of each frame's.

    Returns the answers in the order of ``pairs``. ``bar`` (a progress bar the caller keeps over
    several calls) counts the pairs; without it the call shows its own, labelled ``desc``. With a
    ``scheduler`` address the pairs are registered on that Dask cluster, else in threads here.
    """
    with contextlib.ExitStack() as stack:
        if bar is None:
            bar = stack.enter_context(tqdm(total=len(pairs), desc=desc, unit="pair", leave=False, disable=None))
        if scheduler:
            return _on_cluster(scheduler, register, pairs, feats, mask, options, bar)

        def one(pair):
            a, b, nominal, search = pair
            mask_a, mask_b = (mask[a], mask[b]) if isinstance(mask, dict) else (mask, mask)
            return register(feats[a], feats[b], nominal, search, mask_a=mask_a, mask_b=mask_b, **options)

        answers = []
        with concurrent.futures.ThreadPoolExecutor(thread_budget()) as threads:
            for answer in threads.map(one, pairs):
                answers.append(answer)
                bar.update(1)
        return answers


def _on_cluster(address: str, register: Callable, pairs: list[tuple], feats: dict, mask, options: dict,
                bar: tqdm) -> list:
    """:func:`map_pairs` on the Dask cluster of the scheduler at ``address``."""
    from distributed import as_completed

    with scheduler_client(address) as client:
        tag = uuid.uuid4().hex[:12]          # keys of this call's frames: a frame may come again in the next
        used = sorted({frame for a, b, _, _ in pairs for frame in (a, b)})
        remote = client.scatter({f"frame-{tag}-{k}": feats[k] for k in used}, hash=False)
        if isinstance(mask, dict):
            masks = client.scatter({f"mask-{tag}-{k}": mask[k] for k in used}, hash=False)
            mask_of = {k: masks[f"mask-{tag}-{k}"] for k in used}
        else:
            shared = client.scatter(mask, hash=False)
            mask_of = dict.fromkeys(used, shared)
        futures = [client.submit(register, remote[f"frame-{tag}-{a}"], remote[f"frame-{tag}-{b}"], nominal,
                                 search, mask_a=mask_of[a], mask_b=mask_of[b], pure=False, **options)
                   for a, b, nominal, search in pairs]
        position = {future.key: k for k, future in enumerate(futures)}
        answers = [None] * len(futures)
        for future in as_completed(futures):
            answers[position[future.key]] = future.result()
            bar.update(1)
        return answers
