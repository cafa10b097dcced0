"""Which goal samples vph_node and mpc_node handle (:class:`vphmpc_ros.ros.goals.GoalSamples`): every sample once,
never a late copy of an older one. Samples are (source timestamp [ns], publication sequence number)."""

from vphmpc_ros.ros.goals import GoalSamples


def test_the_second_copy_of_a_sample_is_dropped():
    # a latched publisher's sample reaches the transient-local and the volatile subscription
    samples = GoalSamples()
    assert samples.take(1_000, 1)
    assert not samples.take(1_000, 1)
    assert samples.take(2_000, 2)
    assert not samples.take(2_000, 2)
    assert (samples.duplicates, samples.stale) == (2, 0)


def test_a_late_copy_of_an_older_sample_is_dropped():
    # B (t 2000, #2) came in on the volatile subscription; A (t 1000, #1), resent at the latched one's match,
    # arrives after it: the goal stays B, and B's own latched copy is a duplicate
    samples = GoalSamples()
    assert samples.take(2_000, 2)
    assert not samples.take(1_000, 1)
    assert not samples.take(2_000, 2)
    assert (samples.duplicates, samples.stale) == (1, 1)


def test_samples_of_another_publisher_are_taken_whatever_its_clock_or_count():
    # RViz's third goal (#3) after the simulator's 40th; then a publisher whose clock is behind, with a higher count
    samples = GoalSamples()
    assert samples.take(5_000, 40)
    assert samples.take(6_000, 3)
    assert samples.take(4_000, 7)
    assert (samples.duplicates, samples.stale) == (0, 0)


def test_without_sequence_numbers_every_sample_is_taken():
    # an rmw that gives no sequence numbers: copies cannot be told apart, each is handled (the same goal twice)
    samples = GoalSamples()
    assert all(samples.take(0, 0) for _ in range(3))
    assert samples.take(7, 2**64 - 1) and samples.take(7, 2**64 - 1)
