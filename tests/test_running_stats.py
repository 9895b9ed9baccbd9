"""RunningStats folds blocks of steps: the extremes must equal a step-by-step fold (pure numpy)."""
import numpy as np
import pytest

from sumo_platoon.analysis.metrics import RunningStats


def _reference(n, steps):
    """Step-by-step extremes, written out directly."""
    ref = {"headway_min": np.full(n, np.inf), "headway_max": np.full(n, -np.inf), "gap_min": np.full(n, np.inf),
           "speed_error_max": np.zeros(n), "accel_abs_max": np.zeros(n), "accel_min": np.full(n, np.inf),
           "headway_last": np.full(n, np.nan), "samples": np.zeros(n, dtype=np.int64)}
    for idx, h, e1, a, g in steps:
        for j, i in enumerate(idx):
            if not np.isnan(h[j]):
                ref["headway_min"][i] = min(ref["headway_min"][i], h[j])
                ref["headway_max"][i] = max(ref["headway_max"][i], h[j])
                ref["headway_last"][i] = h[j]
            if not np.isnan(g[j]):
                ref["gap_min"][i] = min(ref["gap_min"][i], g[j])
            ref["speed_error_max"][i] = max(ref["speed_error_max"][i], abs(e1[j]))
            ref["accel_abs_max"][i] = max(ref["accel_abs_max"][i], abs(a[j]))
            ref["accel_min"][i] = min(ref["accel_min"][i], a[j])
            ref["samples"][i] += 1
    return ref


@pytest.mark.parametrize("block", [1, 3, 7, None])
def test_block_fold_equals_step_by_step(block):
    rng = np.random.default_rng(4)
    n = 12
    members = np.arange(n)
    steps = []
    for t in range(50):
        if t == 17:
            members = members[1:]              # the leader arrives: a shorter contiguous block
        if t == 31:
            members = np.delete(members, 4)    # a member vanishes: the indices are no longer a slice
        k = members.size
        h = 1.0 + 0.1 * rng.standard_normal(k)
        h[0] = np.nan                          # nobody ahead of the first member
        h[rng.random(k) < 0.1] = np.nan
        g = 20.0 + rng.standard_normal(k)
        g[0] = np.nan
        steps.append((members.copy(), h, rng.standard_normal(k), rng.standard_normal(k), g))
    stats = RunningStats(n, block=block)
    for idx, h, e1, a, g in steps:
        stats.update(idx, h, e1, a, g)
    frame = stats.frame([f"v{i}" for i in range(n)])
    ref = _reference(n, steps)
    for name in ref:
        np.testing.assert_array_equal(getattr(stats, name), ref[name], err_msg=name)
    assert frame["steps"].tolist() == ref["samples"].tolist()
    assert frame["headway_final"].iloc[5] == ref["headway_last"][5]
