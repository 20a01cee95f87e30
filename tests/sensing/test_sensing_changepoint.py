"""Penalised optimal partitioning against ruptures Pelt (VERIFICATION.md #13)."""

import numpy as np
import pytest
import ruptures as rpt

from shellgrip.sensing.changepoint import OptimalPartition, optimal_partition


def piecewise_linear(rng, n=150):
    x = np.cumsum(rng.uniform(0.5, 1.5, n))
    y = np.where(x < 50, 2 * x, 100 - 3 * (x - 50))
    y = np.where(x > 110, -80 + 0.5 * (x - 110), y)
    return x, y + rng.normal(0, 3, n)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("pen", [30.0, 300.0, 3000.0])
def test_linear_cost_equals_ruptures_costlinear(seed, pen):
    # VERIFICATION.md #13: ischange 'linear' == ruptures Pelt(CostLinear, jump=1, min_size=2)
    x, y = piecewise_linear(np.random.default_rng(seed))
    ours = optimal_partition(y, pen, "linear", x)
    sig = np.column_stack([y, x, np.ones_like(x)])
    theirs = rpt.Pelt(custom_cost=rpt.costs.CostLinear(), min_size=2, jump=1).fit(sig)
    theirs = theirs.predict(pen=pen)[:-1]  # ruptures lists segment ends, the last is n
    assert ours == theirs


@pytest.mark.parametrize("pen", [2.0, 10.0, 40.0])
def test_mean_cost_equals_ruptures_l2(pen):
    # VERIFICATION.md #13: ischange 'mean' == ruptures Pelt('l2', jump=1, min_size=2)
    rng = np.random.default_rng(5)
    y = np.concatenate([rng.normal(0, 1, 80), rng.normal(3, 1, 80), rng.normal(1, 1, 80)])
    ours = optimal_partition(y, pen, "mean")
    theirs = rpt.Pelt(model="l2", min_size=2, jump=1).fit(y).predict(pen=pen)[:-1]
    assert ours == theirs
    if pen >= 10:
        assert ours == [80, 160]  # the true changes (first sample of each new segment)


def test_optimum_beats_every_single_change_and_the_brute_force_small_case():
    # exhaustive check on a tiny signal: the DP's cost is the minimum over all partitions
    import itertools

    rng = np.random.default_rng(7)
    y = np.concatenate([rng.normal(0, 1, 6), rng.normal(4, 1, 6)])
    op = OptimalPartition(3.0, "mean")
    op.extend(y)
    best = np.inf
    for k in range(0, 4):
        for cps in itertools.combinations(range(2, 11), k):
            edges = [0, *cps, 12]
            if min(np.diff(edges)) < 2:
                continue
            best = min(best, op.partition_cost(cps))
    assert op.total_cost() == pytest.approx(best, rel=1e-12)
    assert op.partition_cost(op.changes()) == pytest.approx(best, rel=1e-12)


def test_chunked_feeding_is_identical_and_certain_first_change_is_final():
    x, y = piecewise_linear(np.random.default_rng(2), n=400)
    whole = OptimalPartition(300.0, "linear")
    whole.extend(y, x)
    chunked = OptimalPartition(300.0, "linear")
    decided_at = None
    decided = None
    for i in range(0, 400, 7):
        chunked.extend(y[i:i + 7], x[i:i + 7])
        c = chunked.certain_first_change()
        if decided is None and c is not None:
            decided, decided_at = c, chunked.n
        # once decided, it never changes
        if decided is not None:
            assert chunked.certain_first_change() in (decided, None)
            assert chunked.changes()[0] == decided
    assert chunked.changes() == whole.changes()
    assert chunked.total_cost() == whole.total_cost()  # bit-identical, not approximately
    assert decided == whole.changes()[0]
    assert decided_at is not None and decided_at < 400


def test_bad_parameters():
    with pytest.raises(ValueError, match="penalty"):
        OptimalPartition(-1.0)
    with pytest.raises(ValueError, match="cost"):
        OptimalPartition(1.0, cost="clinear")
    with pytest.raises(ValueError, match="min_size"):
        OptimalPartition(1.0, min_size=1)
    with pytest.raises(ValueError, match="finite"):
        OptimalPartition(1.0, "mean").extend([1.0, np.inf])
