import pytest
import torch

from nerffeat_lite.rendering.sampling import ray_box_intersection, stratified_samples

UNIT = (torch.full((3,), -1.0), torch.full((3,), 1.0))


def test_box_intersection_hand_cases():
    origins = torch.tensor([[0.0, 0.0, -5.0], [0.0, 3.0, -5.0], [0.0, 0.0, 0.0], [0.5, 0.0, -3.0]])
    directions = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    near, far, hit = ray_box_intersection(origins, directions, *UNIT)
    assert hit.tolist() == [True, False, True, True]
    # Direction length 2: parameters are in units of |d|.
    assert near.tolist() == pytest.approx([2.0, 0.0, 0.0, 2.0])
    assert far.tolist() == pytest.approx([3.0, 0.0, 1.0, 4.0])


def test_box_intersection_diagonal_ray_enters_at_the_corner():
    near, far, hit = ray_box_intersection(
        torch.tensor([[-2.0, -2.0, -2.0]]), torch.tensor([[1.0, 1.0, 1.0]]), *UNIT
    )
    assert hit.item() and near.item() == pytest.approx(1.0) and far.item() == pytest.approx(3.0)


def test_ray_pointing_away_misses():
    _, _, hit = ray_box_intersection(
        torch.tensor([[0.0, 0.0, -5.0]]), torch.tensor([[0.0, 0.0, -1.0]]), *UNIT
    )
    assert not hit.item()


def test_stratified_intervals_partition_the_segment_with_one_point_each():
    near, far = torch.tensor([1.0, 2.0]), torch.tensor([3.0, 2.5])
    samples = stratified_samples(near, far, 16, generator=torch.Generator().manual_seed(0))
    assert samples.points.shape == (2, 16)
    torch.testing.assert_close(samples.starts[:, 0], near)
    torch.testing.assert_close(samples.ends[:, -1], far)
    torch.testing.assert_close(samples.starts[:, 1:], samples.ends[:, :-1])
    torch.testing.assert_close(samples.lengths.sum(-1), far - near)
    assert ((samples.points >= samples.starts) & (samples.points <= samples.ends)).all()
    # Jittered: not all at the bin centres.
    assert not torch.allclose(samples.points, (samples.starts + samples.ends) / 2)


def test_unjittered_samples_sit_at_bin_centres_and_seeds_reproduce():
    near, far = torch.zeros(3), torch.ones(3)
    centred = stratified_samples(near, far, 4, jitter=False)
    torch.testing.assert_close(centred.points[0], torch.tensor([0.125, 0.375, 0.625, 0.875]))
    a = stratified_samples(near, far, 8, generator=torch.Generator().manual_seed(3))
    b = stratified_samples(near, far, 8, generator=torch.Generator().manual_seed(3))
    torch.testing.assert_close(a.points, b.points)
