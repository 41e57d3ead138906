"""The place index's hashed descriptors: buckets as sparse on any map size, nearest neighbours found."""

import numpy as np
import pytest

from groundmap.methods.plugins._place_index import POPCOUNT, HashedDescriptors, hash_bits, hash_tables


def _descriptors(count, seed):
    return np.random.default_rng(seed).integers(0, 256, (count, 32), dtype=np.uint8)


def _flip(descriptors, bits, seed):
    """The descriptors with ``bits`` of their 256 bits flipped, at random places."""
    rng = np.random.default_rng(seed)
    out = np.unpackbits(descriptors, axis=1)
    for row in out:
        row[rng.choice(256, bits, replace=False)] ^= 1
    return np.packbits(out, axis=1)


def test_key_bits_grow_with_the_log_of_the_keypoints_so_buckets_stay_as_full():
    occupancy = []
    for count in (2_000, 32_000):
        hashed = HashedDescriptors(_descriptors(count, seed=count), tables=4, seed=0)
        assert hashed.bits == hash_bits(count)
        _, sizes = np.unique(hashed.sorted_keys[0], return_counts=True)
        occupancy.append((sizes ** 2).sum() / sizes.sum())   # the bucket a keypoint sees, on average
    assert hash_bits(32_000) == hash_bits(2_000) + 4
    assert occupancy[1] == pytest.approx(occupancy[0], rel=0.5) and occupancy[1] < 3


def test_more_bits_take_more_tables_up_to_the_most_asked():
    assert hash_tables(10, most=64) < hash_tables(20, most=64) <= 64
    assert hash_tables(30, most=16) == 16


def test_the_nearest_two_of_a_planted_copy_are_found():
    base = _descriptors(20_000, seed=1)
    rows = np.arange(0, 20_000, 97)
    query = _flip(base[rows], 24, seed=2)            # a true match, ~24 of 256 bits off
    hashed = HashedDescriptors(base, tables=16, seed=0)
    q, nearest, best, second = hashed.nearest_two(query)
    assert len(q) >= 0.9 * len(rows)                 # most share a key with their original
    found = nearest == rows[q]
    assert found.mean() > 0.95 and np.all(best[found] == 24) and np.all(second > best)
    exact = POPCOUNT[np.bitwise_xor(query[q], base[nearest])].sum(axis=1)
    assert np.array_equal(exact, best)


def test_an_unrelated_query_finds_no_close_neighbour():
    hashed = HashedDescriptors(_descriptors(5_000, seed=3), tables=16, seed=0)
    _, _, best, second = hashed.nearest_two(_descriptors(200, seed=4))
    assert (best > 64).all() and (best >= 0.8 * second).mean() > 0.9     # the ratio test drops them
