import math

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F

from data_synth.backgrounds import random_background
from nerffeat_lite.stage2.augment import (
    NOISE_STD,
    AugmentConfig,
    Augmenter,
    background_bank,
    shift_out,
)

SIZE = 32
BANK = background_bank(6, SIZE, seed=0)
# Everything off: the geometric transform alone (identity with the default ranges below).
OFF = dict(erase_p=0.0, shift_out_p=0.0, background_p=0.0, jitter_p=0.0, blur_p=0.0, noise_p=0.0)
IDENTITY = dict(rotation_degrees=0.0, scale=(1.0, 1.0), translate=0.0)


def assert_near(actual, expected, atol=1e-6):
    # numpy's check: torch.testing.assert_close imports torch.distributed (seconds) on first use.
    np.testing.assert_allclose(actual.numpy(), expected.numpy(), rtol=0, atol=atol)


def coordinate_images(batch, height=SIZE, width=SIZE):
    """Images whose channels encode their own pixel coordinates: (u / (W-1), v / (H-1), 0.5)."""
    v, u = torch.meshgrid(torch.arange(height), torch.arange(width), indexing="ij")
    image = torch.stack([u / (width - 1), v / (height - 1), torch.full((height, width), 0.5)])
    return image[None].repeat(batch, 1, 1, 1).float()


def interior_pixels(batch, count, margin=3, size=SIZE, seed=0):
    """Random integer pixel centres at least ``margin`` pixels from the border."""
    g = torch.Generator().manual_seed(seed)
    return torch.randint(margin, size - margin, (batch, count, 2), generator=g).float()


def bilinear(images, pixels):
    """Sample ``images (B, C, H, W)`` at ``pixels (B, P, 2)`` (integer pixel centres)."""
    _, _, height, width = images.shape
    grid = torch.stack(
        [(2 * pixels[..., 0] + 1) / width - 1, (2 * pixels[..., 1] + 1) / height - 1], dim=-1
    )
    out = F.grid_sample(images, grid[:, :, None], align_corners=False, padding_mode="border")
    return out[..., 0].permute(0, 2, 1)  # (B, P, C)


def decoded(images, pixels):
    """The input pixel (u, v) that a coordinate image shows at ``pixels``."""
    values = bilinear(images, pixels)
    return torch.stack([values[..., 0] * (SIZE - 1), values[..., 1] * (SIZE - 1)], dim=-1)


def well_inside(pixels, masks):
    """Points whose 2x2 bilinear neighbourhood lies inside the image and on ``masks``."""
    u, v = pixels[..., 0], pixels[..., 1]
    ok = (u >= 0) & (v >= 0) & (u <= SIZE - 1) & (v <= SIZE - 1)
    for du in (0, 1):
        for dv in (0, 1):
            col = (torch.floor(u).long() + du).clamp(0, SIZE - 1)
            row = (torch.floor(v).long() + dv).clamp(0, SIZE - 1)
            ok &= torch.stack([masks[b, row[b], col[b]] for b in range(len(masks))])
    return ok


def homogeneous(pixels):
    return torch.cat([pixels, torch.ones_like(pixels[..., :1])], dim=-1)


def test_content_follows_the_pixels_under_random_affine():
    torch.manual_seed(0)
    batch = 6
    images = coordinate_images(batch)
    masks = torch.ones(batch, SIZE, SIZE, dtype=torch.bool)
    pixels = interior_pixels(batch, 200)
    out = Augmenter(AugmentConfig(**OFF), BANK)(images, masks, pixels)
    # The returned pixels are the returned matrix applied to the input pixels.
    expected = (homogeneous(pixels) @ out.transform.transpose(1, 2))[..., :2]
    assert_near(out.pixels, expected, atol=1e-4)
    ok = well_inside(out.pixels, out.masks)
    assert bool(out.visible[ok].all())
    assert ok.float().mean() > 0.5
    error = (decoded(out.images, out.pixels) - pixels).norm(dim=-1)[ok]
    # The encoding is linear, so bilinear-of-bilinear is exact: a half-pixel convention slip
    # would show as an error of about 0.5 px or more.
    assert error.max() < 0.05


def test_masks_are_resampled_nearest_at_the_inverse_transform():
    torch.manual_seed(1)
    batch = 4
    masks = torch.rand(batch, SIZE, SIZE, generator=torch.Generator().manual_seed(5)) < 0.5
    images = torch.rand(batch, 3, SIZE, SIZE) * masks[:, None]
    out = Augmenter(AugmentConfig(**OFF), BANK)(images, masks, interior_pixels(batch, 4))
    v, u = torch.meshgrid(torch.arange(SIZE), torch.arange(SIZE), indexing="ij")
    grid = torch.stack([u, v, torch.ones_like(u)], dim=-1).double().reshape(-1, 3)
    source = grid @ torch.linalg.inv(out.transform.double()).transpose(1, 2)  # (B, H*W, 3)
    col = torch.floor(source[..., 0] + 0.5).long()
    row = torch.floor(source[..., 1] + 0.5).long()
    inside = (col >= 0) & (col < SIZE) & (row >= 0) & (row < SIZE)
    expected = torch.zeros(batch, SIZE * SIZE, dtype=torch.bool)
    for b in range(batch):
        keep = inside[b]
        expected[b, keep] = masks[b, row[b, keep], col[b, keep]]
    agree = (expected.reshape(batch, SIZE, SIZE) == out.masks).float().mean()
    assert agree > 0.995  # only float ties at exactly half a pixel may differ


def test_pure_rotation_matches_a_hand_computed_rotation_about_the_centre():
    torch.manual_seed(2)
    batch = 5
    images = coordinate_images(batch)
    masks = torch.ones(batch, SIZE, SIZE, dtype=torch.bool)
    pixels = interior_pixels(batch, 200, seed=1)
    config = AugmentConfig(rotation_degrees=90.0, scale=(1.0, 1.0), translate=0.0, **OFF)
    out = Augmenter(config, BANK)(images, masks, pixels)
    centre = ((SIZE - 1) / 2.0, (SIZE - 1) / 2.0)
    angles = []
    for b in range(batch):
        T = out.transform[b].double().numpy()
        angle = math.degrees(math.atan2(-T[1, 0], T[0, 0]))  # cv2: positive = counter-clockwise
        angles.append(angle)
        assert abs(angle) <= 90.0 + 1e-4
        M = cv2.getRotationMatrix2D(centre, angle, 1.0)
        np.testing.assert_allclose(T[:2], M, atol=1e-4)
        expected = np.c_[pixels[b].numpy(), np.ones(len(pixels[b]))] @ M.T
        np.testing.assert_allclose(out.pixels[b].numpy(), expected, atol=1e-3)
    assert np.ptp(angles) > 1.0  # random angles, not one fixed rotation
    # Independently of kornia's pixels: the image shows each input pixel where cv2 puts it.
    M = torch.stack(
        [torch.tensor(cv2.getRotationMatrix2D(centre, a, 1.0), dtype=torch.float32) for a in angles]
    )
    hand = (homogeneous(pixels) @ M.transpose(1, 2))[..., :2]
    ok = well_inside(hand, out.masks)
    assert ok.float().mean() > 0.5
    assert (decoded(out.images, hand) - pixels).norm(dim=-1)[ok].max() < 0.05


def test_erasing_hides_mask_and_points_and_fills_an_occluder():
    torch.manual_seed(3)
    batch = 6
    images = coordinate_images(batch)
    masks = torch.ones(batch, SIZE, SIZE, dtype=torch.bool)
    v, u = torch.meshgrid(torch.arange(SIZE), torch.arange(SIZE), indexing="ij")
    pixels = torch.stack([u, v], dim=-1).reshape(1, -1, 2).repeat(batch, 1, 1).float()
    config = AugmentConfig(**{**OFF, **IDENTITY, "erase_p": 1.0})
    out = Augmenter(config, BANK)(images, masks, pixels)
    assert_near(out.pixels, pixels)
    for b in range(batch):
        erased = ~out.masks[b]
        assert 0 < erased.sum() < SIZE * SIZE
        rows, cols = torch.nonzero(erased, as_tuple=True)
        box = torch.zeros_like(erased)
        box[rows.min() : rows.max() + 1, cols.min() : cols.max() + 1] = True
        assert torch.equal(erased, box)  # one rectangle
        # Every pixel is tracked: exactly the erased ones are invisible.
        assert torch.equal(out.visible[b], ~erased.reshape(-1))
        # The image there is no longer the coordinate code (and not black).
        changed = (out.images[b] - images[b]).abs().amax(dim=0)
        assert bool((changed[erased] > 1e-3).any())
        # An occluder, not kornia's constant fill (0 or the marker's 1) left behind.
        fill = out.images[b][:, erased]
        assert not bool((fill == 0).all()) and not bool((fill == 1).all())
        assert torch.equal(out.images[b][:, ~erased], images[b][:, ~erased])


def test_shift_out_function_matches_an_integer_shift_and_back():
    g = torch.Generator().manual_seed(4)
    images = torch.rand(3, 3, 10, 12, generator=g) + 0.1
    masks = torch.ones(3, 10, 12, dtype=torch.bool)
    shifts = torch.tensor([[3.0, 0.0], [-2.0, 4.0], [0.0, 0.0]])
    out_images, out_masks = shift_out(images, masks, shifts)
    for b, (du, dv) in enumerate(shifts.long().tolist()):
        # Roll out with zero fill, roll back with zero fill: what left the canvas is gone.
        there = torch.zeros_like(images[b])
        src = images[b][:, max(0, -dv) : 10 - max(0, dv), max(0, -du) : 12 - max(0, du)]
        there[:, max(0, dv) : 10 - max(0, -dv), max(0, du) : 12 - max(0, -du)] = src
        back = torch.zeros_like(there)
        back[:, max(0, -dv) : 10 - max(0, dv), max(0, -du) : 12 - max(0, du)] = there[
            :, max(0, dv) : 10 - max(0, -dv), max(0, du) : 12 - max(0, -du)
        ]
        assert_near(out_images[b], back)
        assert torch.equal(out_masks[b], back[0] > 0)
    assert torch.equal(out_images[2], images[2])


def test_shift_out_removes_a_border_band_and_keeps_coordinates():
    torch.manual_seed(5)
    batch = 8
    images = coordinate_images(batch)
    masks = torch.ones(batch, SIZE, SIZE, dtype=torch.bool)
    v, u = torch.meshgrid(torch.arange(SIZE), torch.arange(SIZE), indexing="ij")
    pixels = torch.stack([u, v], dim=-1).reshape(1, -1, 2).repeat(batch, 1, 1).float()
    config = AugmentConfig(**{**OFF, **IDENTITY, "shift_out_p": 1.0})
    out = Augmenter(config, BANK)(images, masks, pixels)
    assert_near(out.pixels, pixels)  # coordinates unchanged
    assert (~out.masks).any()
    for b in range(batch):
        lost = ~out.masks[b]
        full_rows = lost.all(dim=1)
        full_cols = lost.all(dim=0)
        # The lost set is whole rows and columns at the border (a band, or an L of two).
        assert torch.equal(lost, full_rows[:, None] | full_cols[None, :])
        for line in (full_rows, full_cols):
            index = torch.nonzero(line).flatten().tolist()
            if index:
                band = list(range(index[0], index[-1] + 1))
                assert index == band and (index[0] == 0 or index[-1] == SIZE - 1)
        assert torch.equal(out.visible[b], ~lost.reshape(-1))
        assert bool((out.images[b][:, lost] == 0).all())
        assert torch.equal(out.images[b][:, ~lost], images[b][:, ~lost])


def test_background_is_pasted_outside_the_mask_only():
    torch.manual_seed(6)
    batch = 4
    v, u = torch.meshgrid(torch.arange(SIZE), torch.arange(SIZE), indexing="ij")
    disk = (u - 15.5) ** 2 + (v - 15.5) ** 2 < 10.0**2
    masks = disk[None].repeat(batch, 1, 1)
    images = torch.rand(batch, 3, SIZE, SIZE) * masks[:, None]
    pixels = interior_pixels(batch, 50)
    config = AugmentConfig(**{**OFF, **IDENTITY, "background_p": 1.0})
    out = Augmenter(config, BANK)(images, masks, pixels)
    assert torch.equal(out.masks, masks)
    assert_near(out.images[:, :, disk], images[:, :, disk], atol=1e-6)
    outside = out.images[:, :, ~disk]
    assert bool((outside.amax(dim=(1, 2)) > 0).all())
    # Outside the mask each image shows one bank background, possibly flipped.
    flips = [BANK, BANK.flip(-1), BANK.flip(-2), BANK.flip(-1).flip(-2)]
    candidates = torch.cat(flips)[:, :, ~disk]
    for b in range(batch):
        distance = (candidates - outside[b]).abs().amax(dim=(1, 2))
        assert distance.min() < 1e-6


def test_outputs_have_the_documented_shapes_types_and_ranges():
    torch.manual_seed(7)
    batch, count = 5, 40
    masks = torch.zeros(batch, SIZE, SIZE, dtype=torch.bool)
    masks[:, 6:26, 8:24] = True
    images = torch.rand(batch, 3, SIZE, SIZE) * masks[:, None]
    config = AugmentConfig(erase_p=1.0, shift_out_p=1.0, jitter_p=1.0, blur_p=1.0, noise_p=1.0)
    out = Augmenter(config, BANK)(images, masks, interior_pixels(batch, count))
    assert out.images.shape == (batch, 3, SIZE, SIZE) and out.images.dtype == torch.float32
    assert out.masks.shape == (batch, SIZE, SIZE) and out.masks.dtype == torch.bool
    assert out.pixels.shape == (batch, count, 2) and out.pixels.dtype == torch.float32
    assert out.visible.shape == (batch, count) and out.visible.dtype == torch.bool
    assert out.transform.shape == (batch, 3, 3)
    assert float(out.images.min()) >= 0.0 and float(out.images.max()) <= 1.0
    # visible = inside the image and on the final mask at the nearest pixel.
    col = torch.floor(out.pixels[..., 0] + 0.5).long()
    row = torch.floor(out.pixels[..., 1] + 0.5).long()
    for b in range(batch):
        for p in range(count):
            c, r = int(col[b, p]), int(row[b, p])
            inside = 0 <= c < SIZE and 0 <= r < SIZE
            assert bool(out.visible[b, p]) == (inside and bool(out.masks[b, r, c]))


def test_noise_has_the_configured_strength():
    torch.manual_seed(8)
    images = torch.full((4, 3, SIZE, SIZE), 0.5)
    masks = torch.ones(4, SIZE, SIZE, dtype=torch.bool)
    config = AugmentConfig(**{**OFF, **IDENTITY, "noise_p": 1.0})
    out = Augmenter(config, BANK)(images, masks, interior_pixels(4, 3))
    assert abs(float((out.images - 0.5).std()) - NOISE_STD) < 0.2 * NOISE_STD


def test_brightness_and_contrast_jitter_keep_grey_grey_and_move_it():
    """Without saturation and hue ranges the jitter changes the levels of a grey image but not its
    colour; with a hue range it colours a colourful image differently per channel."""
    torch.manual_seed(9)
    grey = torch.linspace(0.2, 0.8, SIZE)[None, None, None].expand(6, 3, SIZE, SIZE).contiguous()
    masks = torch.ones(6, SIZE, SIZE, dtype=torch.bool)
    levels = AugmentConfig(**{**OFF, **IDENTITY, "jitter_p": 1.0, "jitter": (0.2, 0.2, 0.0, 0.0)})
    out = Augmenter(levels, BANK)(grey, masks, interior_pixels(6, 3)).images
    assert_near(out[:, 0], out[:, 1], atol=1e-5)
    assert_near(out[:, 1], out[:, 2], atol=1e-5)
    assert float((out - grey).abs().amax()) > 0.01
    still = AugmentConfig(**{**OFF, **IDENTITY, "jitter_p": 1.0, "jitter": (0.0, 0.0, 0.0, 0.0)})
    assert_near(Augmenter(still, BANK)(grey, masks, interior_pixels(6, 3)).images, grey, 1e-5)


def test_same_seed_same_batch_and_other_seed_other_batch():
    masks = torch.zeros(3, SIZE, SIZE, dtype=torch.bool)
    masks[:, 5:27, 7:25] = True
    images = torch.rand(3, 3, SIZE, SIZE, generator=torch.Generator().manual_seed(0))
    images = images * masks[:, None]
    pixels = interior_pixels(3, 30)
    config = AugmentConfig(erase_p=1.0, shift_out_p=1.0, jitter_p=1.0, blur_p=1.0, noise_p=1.0)
    augmenter = Augmenter(config, BANK)

    def run(seed):
        torch.manual_seed(seed)
        return augmenter(images, masks, pixels)

    first, second, other = run(11), run(11), run(12)
    for name in ("images", "masks", "pixels", "visible", "transform"):
        assert torch.equal(getattr(first, name), getattr(second, name)), name
    assert not torch.equal(first.images, other.images)


def test_background_bank_is_seeded_and_in_range():
    bank = background_bank(3, 16, seed=1)
    assert bank.shape == (3, 3, 16, 16) and bank.dtype == torch.float32
    assert float(bank.min()) >= 0.0 and float(bank.max()) <= 1.0
    assert torch.equal(bank, background_bank(3, 16, seed=1))
    assert not torch.equal(bank, background_bank(3, 16, seed=2))
    with pytest.raises(ValueError, match="count"):
        background_bank(0, 16, seed=0)

    with pytest.raises(ValueError, match="context"):
        background_bank(3, 16, seed=0, context=0.5)


def test_background_bank_context_one_is_the_whole_background():
    rng = np.random.default_rng(4)
    expected = np.stack([random_background(rng, 16, 16) for _ in range(3)])
    bank = background_bank(3, 16, seed=4, context=1.0)
    assert torch.allclose(bank, torch.from_numpy(expected).float().permute(0, 3, 1, 2))


def test_background_bank_context_enlarges_the_clutter():
    # Windows of a larger canvas hold larger shapes and slower colour noise, so neighbouring
    # pixels differ less than in backgrounds drawn whole at the crop size.
    def mean_step(bank):
        return float((bank[..., 1:] - bank[..., :-1]).abs().mean())

    whole = mean_step(background_bank(64, 32, seed=0, context=1.0))
    window = mean_step(background_bank(64, 32, seed=0, context=2.5))
    assert window < 0.7 * whole, (window, whole)


GOOD_IMAGES = torch.zeros(2, 3, SIZE, SIZE)
GOOD_MASKS = torch.zeros(2, SIZE, SIZE, dtype=torch.bool)
GOOD_PIXELS = torch.zeros(2, 5, 2)


@pytest.mark.parametrize(
    ("images", "masks", "pixels", "name"),
    [
        (torch.zeros(2, SIZE, SIZE, 3), GOOD_MASKS, GOOD_PIXELS, "images"),
        (torch.zeros(2, 1, SIZE, SIZE), GOOD_MASKS, GOOD_PIXELS, "images"),
        (GOOD_IMAGES.to(torch.uint8), GOOD_MASKS, GOOD_PIXELS, "images"),
        (GOOD_IMAGES + 2.0, GOOD_MASKS, GOOD_PIXELS, "images"),
        (GOOD_IMAGES * float("nan"), GOOD_MASKS, GOOD_PIXELS, "images"),
        (GOOD_IMAGES, GOOD_MASKS.float(), GOOD_PIXELS, "masks"),
        (GOOD_IMAGES, GOOD_MASKS[:, :-1], GOOD_PIXELS, "masks"),
        (GOOD_IMAGES, GOOD_MASKS, torch.zeros(2, 5, 3), "pixels"),
        (GOOD_IMAGES, GOOD_MASKS, torch.zeros(3, 5, 2), "pixels"),
        (GOOD_IMAGES, GOOD_MASKS, torch.zeros(2, 5, 2, dtype=torch.long), "pixels"),
        (GOOD_IMAGES, GOOD_MASKS, GOOD_PIXELS * float("inf"), "pixels"),
        (torch.zeros(2, 3, 16, 16), torch.zeros(2, 16, 16, dtype=torch.bool), GOOD_PIXELS, "backg"),
    ],
)
def test_bad_input_names_the_argument(images, masks, pixels, name):
    augmenter = Augmenter(AugmentConfig(), BANK)
    with pytest.raises(ValueError, match=name):
        augmenter(images, masks, pixels)


def test_bad_backgrounds_and_config_raise():
    with pytest.raises(ValueError, match="backgrounds"):
        Augmenter(AugmentConfig(), torch.zeros(3, SIZE, SIZE))
    with pytest.raises(ValueError, match="backgrounds"):
        Augmenter(AugmentConfig(), BANK + 1.0)
    for field, value in [
        ("rotation_degrees", -1.0),
        ("rotation_degrees", 200.0),
        ("scale", (1.2, 0.8)),
        ("scale", (0.0, 1.0)),
        ("scale", 1.0),
        ("translate", 1.5),
        ("erase_p", 1.1),
        ("erase_scale", (0.0, 0.1)),
        ("shift_out_p", -0.1),
        ("shift_out_max", 2.0),
        ("background_p", float("nan")),
        ("jitter_p", 2.0),
        ("jitter", (0.1, 0.1, 0.1)),
        ("jitter", (0.1, -0.1, 0.0, 0.0)),
        ("jitter", (0.0, 0.0, 0.0, 0.6)),
        ("jitter", 0.2),
        ("blur_p", -1.0),
        ("noise_p", 1.5),
    ]:
        with pytest.raises(ValueError, match=field):
            AugmentConfig(**{field: value})
