"""The fixed-order device sum (warpdem.engine.reduction) against a float64 sum on the host: the strided method on any
device, the tree method on a GPU (WARPDEM_TEST_DEVICE=cuda:0; on the CPU it must be refused)."""

import numpy as np
import pytest
import warp as wp

from helpers import DEVICE
from warpdem.engine.reduction import PairSum, SegmentedPairSum

GPU = wp.get_device(DEVICE).is_cuda
# (method, first-stage fan-in): the device's default, a GPU's shorter strided first stage on any device, and the
# tree where a GPU runs the tests
METHODS = [(None, None), ("strided", 4)] + ([("tree", None)] if GPU else [])


@pytest.mark.parametrize("method,first_stage", METHODS)
@pytest.mark.parametrize("count", [1, 31, 32, 33, 1025, 2048, 2049, 181_704])
def test_pair_sum_matches_float64_and_repeats_bitwise(count, method, first_stage):
    rng = np.random.default_rng(count)
    first = rng.normal(size=(count, 3)).astype(np.float32)
    second = rng.uniform(-5.0, 5.0, size=(count, 3)).astype(np.float32)
    a = wp.array(first, dtype=wp.vec3, device=DEVICE)
    b = wp.array(second, dtype=wp.vec3, device=DEVICE)
    total = PairSum(count, DEVICE, first_stage, method=method)
    total.launch(a, b)
    got_first, got_second = total.total_first.numpy()[0], total.total_second.numpy()[0]
    # float32 sums of at most 32 terms in order a launch (a tree's 8, then 8 levels of 256 lanes): the error is a few
    # ulp of sum |x| per launch
    for got, x in ((got_first, first), (got_second, second)):
        exact = x.astype(np.float64).sum(axis=0)
        bound = 4 * total.launches * 32 * np.finfo(np.float32).eps * np.abs(x).astype(np.float64).sum(axis=0)
        assert np.all(np.abs(got - exact) <= bound + 1e-30)
    total.launch(a, b)  # the same order again: bitwise the same
    assert np.array_equal(total.total_first.numpy()[0], got_first)
    assert np.array_equal(total.total_second.numpy()[0], got_second)


@pytest.mark.parametrize("method,first_stage", METHODS)
def test_segmented_sum_is_bitwise_each_segment_alone(method, first_stage):
    # segments of unequal lengths (one stage to four; a tree's one block to 20), placed with gaps in one array: each
    # total equals the PairSum of that segment alone bit for bit, and the float64 sum within the same bound as above
    counts, gap = [1, 31, 33, 1025, 40_000], 7
    starts = list(np.cumsum([0] + [c + gap for c in counts[:-1]]))
    rng = np.random.default_rng(5)
    size = starts[-1] + counts[-1]
    first = rng.normal(size=(size, 3)).astype(np.float32)
    second = rng.uniform(-5.0, 5.0, size=(size, 3)).astype(np.float32)
    total = SegmentedPairSum(counts, starts, DEVICE, first_stage, method=method)
    total.launch(wp.array(first, dtype=wp.vec3, device=DEVICE), wp.array(second, dtype=wp.vec3, device=DEVICE))
    got_first, got_second = total.total_first.numpy(), total.total_second.numpy()
    for s, (c, s0) in enumerate(zip(counts, starts)):
        alone = PairSum(c, DEVICE, first_stage, method=method)
        alone.launch(wp.array(first[s0:s0 + c], dtype=wp.vec3, device=DEVICE),
                     wp.array(second[s0:s0 + c], dtype=wp.vec3, device=DEVICE))
        assert np.array_equal(got_first[s], alone.total_first.numpy()[0]), s
        assert np.array_equal(got_second[s], alone.total_second.numpy()[0]), s
        exact = first[s0:s0 + c].astype(np.float64).sum(axis=0)
        bound = 4 * alone.launches * 32 * np.finfo(np.float32).eps * np.abs(first[s0:s0 + c]).sum(axis=0)
        assert np.all(np.abs(got_first[s] - exact) <= bound + 1e-30)


@pytest.mark.skipif(GPU, reason="the CPU's refusal of a tree sum")
def test_a_tree_sum_is_refused_on_the_cpu():
    # Warp's CPU backend runs a tiled launch with one thread a block: a tree there would sum one lane of 256
    with pytest.raises(ValueError, match="a tree sum runs on a GPU only.*use method 'strided'"):
        PairSum(100, DEVICE, method="tree")
    with pytest.raises(ValueError, match="a tree sum runs on a GPU only"):
        SegmentedPairSum([10, 20], [0, 10], DEVICE, method="tree")
