import pytest
import torch

from nerffeat_lite.stage2 import unet
from nerffeat_lite.stage2.unet import UNet, runnable_dtype


@pytest.mark.parametrize("stem_stride, dilation", [(1, 1), (2, 1), (1, 4)])
@pytest.mark.parametrize("size", [(64, 64), (33, 47), (17, 9), (1, 1)])
def test_output_has_the_input_resolution_for_any_size(size, stem_stride, dilation):
    net = UNet(12, (4, 8, 16), stem_stride=stem_stride, bottleneck_dilation=dilation)
    features, mask_logits = net(torch.rand(2, 3, *size))
    assert features.shape == (2, 12, *size)
    assert mask_logits.shape == (2, *size)


@pytest.mark.parametrize("norm, mode", [("group", "train"), ("group", "eval"), ("batch", "eval")])
def test_batch_items_are_independent(norm, mode):
    # GroupNorm normalises per image; BatchNorm in eval mode with its running statistics: an
    # image's output does not depend on its batch mates.
    torch.manual_seed(0)
    net = UNet(feature_dim=3, widths=(4, 8), norm=norm)
    net.train()
    net(torch.rand(4, 3, 20, 20))  # BatchNorm's running statistics move off their start
    net.train(mode == "train")
    images = torch.rand(3, 3, 20, 20)
    alone, _ = net(images[:1])
    together, _ = net(images)
    torch.testing.assert_close(alone, together[:1], atol=1e-5, rtol=1e-4)


def test_batchnorm_trains_on_batch_statistics_and_evaluates_on_running_ones():
    torch.manual_seed(0)
    net = UNet(feature_dim=3, widths=(4, 8), norm="batch")
    norms = [m for m in net.modules() if isinstance(m, torch.nn.BatchNorm2d)]
    # Three blocks (two encoder levels, one decoder level), two norms each.
    assert len(norms) == 6 and not any(isinstance(m, torch.nn.GroupNorm) for m in net.modules())
    images = torch.rand(3, 3, 20, 20)
    net(images)
    assert all(m.num_batches_tracked.item() == 1 for m in norms)
    # A pair's batch statistics differ from the trio's: in train mode the output depends on them.
    assert not torch.allclose(net(images[:2])[0], net(images)[0][:2])
    assert UNet(3, (4, 8), norm="batch").config()["norm"] == "batch"
    with pytest.raises(ValueError, match="norm"):
        UNet(3, (4, 8), norm="instance")


def test_a_strided_stem_runs_the_levels_at_half_resolution():
    net = UNet(feature_dim=3, widths=(4, 8), stem_stride=2)
    seen = []
    net.encoder[0].register_forward_hook(lambda module, args, out: seen.append(out.shape))
    features, _ = net(torch.rand(1, 3, 32, 40))
    assert seen == [(1, 4, 16, 20)] and features.shape == (1, 3, 32, 40)
    assert UNet(3, (4, 8), stem_stride=2).config()["stem_stride"] == 2


@pytest.mark.parametrize("upsample", ["nearest", "bilinear"])
def test_the_decoder_doubles_the_coarser_map_by_the_chosen_interpolation(upsample):
    net = UNet(feature_dim=3, widths=(4, 8), upsample=upsample).eval()
    coarse, decoder_input = [], []
    net.encoder[1].register_forward_hook(lambda module, args, out: coarse.append(out))
    net.decoder[0].register_forward_hook(lambda module, args, out: decoder_input.append(args[0]))
    net(torch.rand(2, 3, 12, 10))
    upsampled = decoder_input[0][:, :8]  # the skip's 4 channels follow
    if upsample == "nearest":  # each value repeated over a 2 x 2 block
        expected = coarse[0].repeat_interleave(2, dim=2).repeat_interleave(2, dim=3)
    else:  # interior values: 3/4 of the nearer and 1/4 of the farther coarse value per axis
        c = coarse[0]
        rows = 0.75 * c[:, :, 1:2] + 0.25 * c[:, :, 0:1]  # output row 2: coarse rows 1 and 0
        expected = 0.75 * rows[..., 1:2] + 0.25 * rows[..., 0:1]  # output column 2 likewise
        upsampled = upsampled[:, :, 2:3, 2:3]
    torch.testing.assert_close(upsampled, expected)
    assert UNet(3, (4, 8), upsample=upsample).config()["upsample"] == upsample
    with pytest.raises(ValueError, match="upsample"):
        UNet(3, (4, 8), upsample="bicubic")


@pytest.mark.parametrize("dilation", [1, 2, 4])
def test_the_deepest_level_sees_taps_spaced_by_its_dilation(dilation):
    # Two 3x3 convolutions with taps d apart: an output pixel depends on exactly the input
    # pixels at offsets (i d, j d), |i|, |j| <= 2, of the block's input map.
    net = UNet(3, (4, 8, 8), bottleneck_dilation=dilation)
    block = net.encoder[-1]
    x = torch.rand(1, 8, 21, 21, requires_grad=True)
    block[3](block[0](x))[0, :, 10, 10].sum().backward()
    seen = torch.nonzero(x.grad[0].abs().sum(0)) - 10
    offsets = torch.arange(-2, 3) * dilation
    expected = torch.cartesian_prod(offsets, offsets)
    assert sorted(map(tuple, seen.tolist())) == sorted(map(tuple, expected.tolist()))
    assert all(b[0].dilation == (1, 1) for b in list(net.encoder[:-1]) + list(net.decoder))
    # The same weights as the plain U-Net: the dilation costs no parameters.
    plain = UNet(3, (4, 8, 8)).state_dict()
    assert {k: v.shape for k, v in net.state_dict().items()} == {
        k: v.shape for k, v in plain.items()
    }
    assert UNet(**net.config()).bottleneck_dilation == dilation
    with pytest.raises(ValueError, match="bottleneck_dilation"):
        UNet(3, (4, 8), bottleneck_dilation=0)


@pytest.mark.parametrize("norm", ["group", "batch"])
def test_bfloat16_compute_gives_float32_outputs_close_to_the_float32_network(norm):
    torch.manual_seed(0)
    exact = UNet(feature_dim=12, widths=(8, 8, 16), stem_stride=2, norm=norm)
    fast = UNet(**{**exact.config(), "compute_dtype": "bfloat16"})
    fast.load_state_dict(exact.state_dict())
    images = torch.rand(2, 3, 32, 32)
    (want, want_mask), (got, got_mask) = exact(images), fast(images)
    assert got.dtype == torch.float32 and got_mask.dtype == torch.float32
    # bfloat16 keeps 8 significant bits: errors of about 1 % of the outputs' scale, not more.
    scale = want.abs().max()
    assert 0 < (got - want).abs().max() < 0.05 * scale
    assert (got_mask - want_mask).abs().max() < 0.05 * want_mask.abs().max()
    got.sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in fast.parameters())


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="images"):
        UNet()(torch.rand(3, 16, 16))
    with pytest.raises(ValueError, match="stem_stride"):
        UNet(stem_stride=0)
    with pytest.raises(ValueError, match="compute_dtype"):
        UNet(compute_dtype="float16")


def test_bfloat16_runs_as_float32_where_the_cpu_lacks_it(monkeypatch):
    monkeypatch.setattr(unet, "native_bfloat16", lambda: False)
    assert runnable_dtype("bfloat16") == "float32" and runnable_dtype("float32") == "float32"
    monkeypatch.setattr(unet, "native_bfloat16", lambda: True)
    assert runnable_dtype("bfloat16") == "bfloat16" and runnable_dtype("float32") == "float32"
    with pytest.raises(ValueError, match="compute_dtype"):
        runnable_dtype("float16")


def test_batchnorm_running_statistics_start_at_the_first_batch():
    torch.manual_seed(0)
    norm = unet.FirstBatchNorm2d(3)
    first, second = torch.rand(4, 3, 5, 5) * 3 + 2, torch.rand(4, 3, 5, 5)
    norm(first)
    # Written out: the first batch's per-channel mean and unbiased variance, not 0.1 of them.
    torch.testing.assert_close(norm.running_mean, first.mean(dim=(0, 2, 3)))
    torch.testing.assert_close(norm.running_var, first.var(dim=(0, 2, 3), unbiased=True))
    norm(second)  # then the usual exponential average with momentum 0.1
    torch.testing.assert_close(
        norm.running_mean, 0.9 * first.mean(dim=(0, 2, 3)) + 0.1 * second.mean(dim=(0, 2, 3))
    )
    assert norm.momentum == 0.1
    assert set(norm.state_dict()) == set(torch.nn.BatchNorm2d(3).state_dict())


def test_both_memory_layouts_compute_the_same_outputs():
    torch.manual_seed(0)
    net = UNet(feature_dim=5, widths=(8, 16), stem_stride=2, norm="batch")
    assert net.channels_last and net.head.weight.is_contiguous(memory_format=torch.channels_last)
    images = torch.rand(3, 3, 21, 30)
    net.train()
    features, masks = net(images)
    (features.square().mean() + masks.mean()).backward()
    grads = [p.grad.clone() for p in net.parameters()]
    net.zero_grad()
    net.use_channels_last(False)
    assert net.head.weight.is_contiguous()
    net.train()
    plain_features, plain_masks = net(images)
    (plain_features.square().mean() + plain_masks.mean()).backward()
    assert torch.allclose(features, plain_features, atol=1e-5)
    assert torch.allclose(masks, plain_masks, atol=1e-5)
    for g, p in zip(grads, net.parameters(), strict=True):
        assert torch.allclose(g, p.grad, atol=1e-5)
