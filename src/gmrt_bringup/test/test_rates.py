"""`gmrt rates`' count of the messages a subscriber missed (gmrt_bringup.rates.TopicRate; no graph)."""
import pytest

from gmrt_bringup.rates import TopicRate

P = 10_000_000      # ns: /clock's 100 Hz grid


def _seen(ks) -> TopicRate:
    r = TopicRate('/clock', 'rosgraph_msgs/msg/Clock')
    for k in ks:
        r.add(k * P / 1e9, k * P)
    return r


def test_every_message_received_drops_none():
    r = _seen(range(100))
    assert (r.received, r.dropped, r.period_ns) == (100, 0, P)


def test_a_subscriber_behind_from_the_start_counts_what_it_missed():
    """Every second message for a while (it fell behind), then all: the gaps of two periods are drops.
    (The running minimum of the gaps took 2 periods for the grid until it saw one gap of one.)"""
    ks = list(range(0, 200, 2)) + list(range(200, 300))
    r = _seen(ks)
    assert r.period_ns == P
    assert r.dropped == 100         # 299 periods, 300 grid points, 200 received
    assert (r.received + r.dropped - 1) / (r.last - r.first) == pytest.approx(100.0, rel=1e-12)   # the test's grid


def test_gaps_of_two_and_three_periods_still_give_the_grid():
    r = _seen([0, 2, 5, 7, 10, 12, 15])
    assert r.period_ns == P and r.dropped == 16 - 7


def test_stamps_off_a_grid_are_counted_against_the_smallest_gap():
    r = TopicRate('/x', 'std_msgs/msg/Header')
    t = 0
    for g in [10_000_001, 9_999_999, 20_000_003, 10_000_000, 30_000_001]:
        r.add(t / 1e9, t)
        t += g
    r.add(t / 1e9, t)
    assert r.dropped == 1 + 2


def test_a_repeated_or_older_stamp_adds_no_gap():
    r = _seen([0, 1, 1, 0, 2, 3])
    assert r.received == 6 and r.dropped == 0 and r.period_ns == P
