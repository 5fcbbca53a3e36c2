"""Approximate time synchroniser and latest-value holder, on hand-made stamp sequences."""

from __future__ import annotations

import pytest

from dragline_perception.ranging.errors import RangingError
from dragline_perception.ranging.sync import ApproximateTimeSync, LatestValue, SyncedPair

MS = 1_000_000  # nanoseconds per millisecond


def feed(sync: ApproximateTimeSync, events: list[tuple[str, int]]) -> list[tuple[int, int]]:
    """Offer ``(side, stamp_ms)`` events in order; the emitted pairs as ``(left_ms, right_ms)``."""
    pairs = []
    for side, stamp_ms in events:
        add = sync.add_left if side == "L" else sync.add_right
        pair = add(stamp_ms * MS, f"{side}{stamp_ms}")
        if pair is not None:
            assert isinstance(pair, SyncedPair)
            assert pair.left == f"L{pair.left_stamp_ns // MS}"
            assert pair.right == f"R{pair.right_stamp_ns // MS}"
            pairs.append((pair.left_stamp_ns // MS, pair.right_stamp_ns // MS))
    return pairs


def test_jittered_streams_pair_one_to_one() -> None:
    # Reference: 10 Hz streams with a few ms of jitter, pairs written out by hand.
    sync = ApproximateTimeSync(slop_s=0.02)
    events = [
        ("L", 0),
        ("R", 3),
        ("L", 100),
        ("R", 96),
        ("R", 205),
        ("L", 199),
        ("L", 300),
        ("R", 311),
    ]
    assert feed(sync, events) == [(0, 3), (100, 96), (199, 205), (300, 311)]
    assert (sync.pairs, sync.dropped_left, sync.dropped_right) == (4, 0, 0)
    assert sync.pending_left == sync.pending_right == 0


def test_slop_boundary_is_inclusive() -> None:
    # Reference: |dt| = slop pairs, slop + 1 ns does not.
    sync = ApproximateTimeSync(slop_s=0.01)
    assert sync.add_left(0, "a") is None
    assert sync.add_right(10 * MS + 1, "b") is None
    pair = sync.add_left(20 * MS + 1, "c")
    assert pair is not None and pair.skew_ns == -10 * MS


def test_missing_frame_drops_the_orphan() -> None:
    # Reference: right frame 100 never arrives; left 100 waits, then is dropped at the next pair.
    sync = ApproximateTimeSync(slop_s=0.02)
    events = [("L", 0), ("R", 2), ("L", 100), ("L", 200), ("R", 201), ("L", 300), ("R", 299)]
    assert feed(sync, events) == [(0, 2), (200, 201), (300, 299)]
    assert (sync.pairs, sync.dropped_left, sync.dropped_right) == (3, 1, 0)


def test_closest_partner_is_chosen() -> None:
    # Reference: two queued right items within the slop; the nearer one pairs, the older drops.
    sync = ApproximateTimeSync(slop_s=0.05)
    # R60 and R90 wait (no left yet); L100 is within 50 ms of both and takes the nearer R90.
    assert feed(sync, [("R", 60), ("R", 90), ("L", 100)]) == [(100, 90)]
    assert sync.dropped_right == 1  # R60, older than R90
    sync = ApproximateTimeSync(slop_s=0.05)
    assert feed(sync, [("R", 80), ("R", 110), ("L", 100)]) == [(100, 110)]
    assert sync.dropped_right == 1  # R80 older than R110


def test_out_of_order_arrival() -> None:
    # Reference: right frames arrive 200 before 100; each still meets its left partner.
    sync = ApproximateTimeSync(slop_s=0.01)
    events = [("R", 200), ("R", 100), ("L", 100), ("L", 200)]
    assert feed(sync, events) == [(100, 100), (200, 200)]
    assert (sync.dropped_left, sync.dropped_right) == (0, 0)


def test_late_item_older_than_a_pair_is_dropped() -> None:
    # Reference: a left frame stamped before the last paired left frame can never pair in order.
    sync = ApproximateTimeSync(slop_s=0.01)
    assert feed(sync, [("L", 100), ("R", 100), ("L", 90), ("R", 95)]) == [(100, 100)]
    assert sync.dropped_left == 1 and sync.dropped_right == 1  # R95 too: older than R100


def test_one_stream_silent_keeps_queue_bounded() -> None:
    # Reference: the right camera stops; the left queue holds queue_size items, drops the rest.
    sync = ApproximateTimeSync(slop_s=0.01, queue_size=3)
    events = [("L", 0), ("R", 0)] + [("L", 100 * k) for k in range(1, 11)]
    assert feed(sync, events) == [(0, 0)]
    assert sync.pending_left == 3 and sync.dropped_left == 7
    # When it comes back it pairs with the newest left frames it meets.
    assert feed(sync, [("R", 1000)]) == [(1000, 1000)]
    assert sync.dropped_left == 9 and sync.pending_left == 0


def test_bad_parameters_rejected() -> None:
    # Reference: hand cases.
    with pytest.raises(RangingError, match="slop_s"):
        ApproximateTimeSync(slop_s=-0.1)
    with pytest.raises(RangingError, match="queue_size"):
        ApproximateTimeSync(slop_s=0.1, queue_size=0)
    with pytest.raises(RangingError, match="max_age_s"):
        LatestValue(max_age_s=float("nan"))


def test_latest_value_age_and_order() -> None:
    # Reference: hand-made tilt readings at 0.1 s spacing with a 0.25 s max age.
    tilt: LatestValue[float] = LatestValue(max_age_s=0.25)
    assert tilt.get(0) is None and tilt.stamp_ns is None
    assert tilt.update(100 * MS, 1.40)
    assert tilt.get(300 * MS) == 1.40
    assert tilt.get(350 * MS) == 1.40  # exactly max age: still fresh
    assert tilt.get(351 * MS) is None  # stale
    assert tilt.get(50 * MS) == 1.40  # reading slightly newer than the image: fresh
    assert not tilt.update(90 * MS, 1.30)  # older reading ignored
    assert tilt.get(200 * MS) == 1.40
    assert tilt.update(200 * MS, 1.45) and tilt.stamp_ns == 200 * MS
    assert tilt.get(200 * MS) == 1.45
