"""The located decision: does the best peak of a search stand out from its distinct rivals?

A whole-map search scores every placement. Where the query is not in the
map, or its true place scores poorly, the best peak is only the highest of
many chance peaks, and the next chance peaks lie just below it. Where the
query is in the map, its peak stands out from them. How far a peak must
stand out depends on the floor, the features, the query's size and how much
the query changed since the survey; all of that shows in the spacing of the
rivals found by the same search, so the test scales itself, needs no null
searches at map build and never sees an evaluation query.

Scores are taken as ``z = −log(1 − s²)``. For the normalized correlation of
a template with unrelated texture of ``n`` independent complex samples,
``s²`` follows Beta(1, n − 1), so ``z`` is exponential with rate ``n − 1``
(in the upper tail also for real features): the form is known, the scale
is not. By the Rényi representation the normalized spacings
``i·(z_(i) − z_(i+1))`` of the top order statistics of an exponential
sample are independent exponentials of one scale. The best peak's gap to
the best rival, over the scale estimated from the rivals' spacings, is
then F(2, 2(K − 1))-distributed under the null for K rivals, whatever the
scale, and its tail is the probability that a chance peak stands out as
far (:func:`stand_out_probability`).

What it assumes, and where it breaks (docs/beyond-the-thesis.md): rivals
are chance peaks. Where the floor repeats, a rival can be a true copy of
the query's floor; the best then does not stand out from it, and the query
is not located (ambiguous), which is right for an exact copy and costs
located queries where the copy is only partial.
"""

from __future__ import annotations

import numpy as np

#: Distinct rivals whose spacings give the chance peaks' scale: 15 spacings, so the test's
#: threshold is within 20 % of the one a known scale would give at 0.3 %.
RIVALS = 16

#: Fewest rivals the test accepts (two spacings).
MIN_RIVALS = 3

#: Rivals are at most this share of the distinct places a surface holds (its ``room``), so that they
#: stay in the chance peaks' upper tail, where the exponential form holds; but at least
#: :data:`TAIL_RIVALS`. On a 40-frame map a whole frame has room for about 37 places: 16 rivals
#: reached into its bulk and located 31 % of the whole-frame queries, 8 rivals 74 %.
TAIL_SHARE = 1 / 8
TAIL_RIVALS = 8


def chance_z(scores) -> np.ndarray:
    """``−log(1 − s²)`` of Schwartz scores: exponentially distributed for chance matches."""
    s = np.clip(np.asarray(scores, np.float64), 0.0, 1.0 - 1e-12)
    return -np.log1p(-s * s)


def stand_out_probability(best: float, rivals, *, room: float | None = None) -> float:
    """Probability that a chance peak stands out from ``rivals`` as far as ``best`` does.

    Parameters
    ----------
    best : float
        The best peak's score.
    rivals : array_like
        Scores of its distinct rivals on the same surface
        (:func:`methods.core.peaks.distinct_rivals`), any order.
    room : float, optional
        How many distinct places the surface holds; only the best
        ``max(TAIL_RIVALS, TAIL_SHARE·room)`` rivals are then used.

    Returns
    -------
    float
        In (0, 1]; 1 when there are fewer than :data:`MIN_RIVALS` rivals or
        ``best`` does not exceed the best rival.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> chance = np.sqrt(-np.expm1(-rng.exponential(0.05, 2000)))   # scores of a chance surface
    >>> top = np.sort(chance)[::-1]
    >>> bool(stand_out_probability(top[0], top[1:17]) > 0.01)       # its own best is chance
    True
    >>> bool(stand_out_probability(0.95, top[1:17]) < 0.001)        # a true match stands out
    True
    """
    ranked = np.sort(np.asarray(rivals, np.float64))[::-1]
    if room is not None:
        ranked = ranked[:max(TAIL_RIVALS, int(TAIL_SHARE * room))]
    if len(ranked) < MIN_RIVALS:
        return 1.0
    z = chance_z(np.concatenate([[best], ranked]))
    if z[0] <= z[1]:
        return 1.0
    spacings = len(ranked) - 1                          # between the rivals, orders 2 … K + 1
    scale = float(np.mean(np.arange(2, len(ranked) + 1) * (z[1:-1] - z[2:])))
    if scale <= 0.0:                                    # rivals all equal: nothing is chance-like
        return 0.0
    return float((1.0 + (z[0] - z[1]) / scale / spacings) ** (-spacings))
