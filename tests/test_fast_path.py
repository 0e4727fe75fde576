"""`train.fast_path` computes the same nets as the plain computation: trimmed margins, the
matmul head and the separable upsampling give the plain values and gradients (float64, to
rounding) for every approach and frame size, and train to the same losses."""

from __future__ import annotations

import pytest
import torch
from helpers import composed
from test_stacked import config as train_config
from test_stacked import frames
from torch.utils._python_dispatch import TorchDispatchMode

from trip_exp.approaches import build_model, get, input_channels
from trip_exp.config import options
from trip_exp.models import FCN32s, place, set_fast_path
from trip_exp.models.margins import PAD, adjust, axis_plan
from trip_exp.models.vgg_fcn import BLOCK_SHAPES, CONV_LAYERS, Upscore
from trip_exp.pretraining.pretrain import spec
from trip_exp.training.loop import TrainSettings, train

# The approaches that train a net of their own (a combining one runs its sources' nets).
APPROACHES = [(f, m) for f in options("fusion") if get(f).trains for m in get(f).modalities]


def random_biases(net):
    """Nonzero biases: with Caffe's zero biases every margin row would be 0 and alike anyway."""
    for m in net.modules():
        if isinstance(m, torch.nn.Conv2d):
            torch.nn.init.normal_(m.bias, 0.0, 0.5)
    return net


def both_paths(net, inputs):
    """Outputs and parameter gradients of `net` on the plain and on the fast path."""
    results = []
    for fast in (False, True):
        set_fast_path(net, fast)
        out = net(*inputs)
        weights = torch.linspace(-1, 1, out.numel(), dtype=out.dtype).view_as(out)
        params = [p for p in net.parameters() if p.requires_grad]
        results.append((out, torch.autograd.grad((out * weights).sum(), params)))
    return results


CASES = [(f, m, (37, 53), []) for f, m in APPROACHES] + [
    ("none", "rgb", (135, 240), []),  # the cpu profile's frame size
    ("late_prop", "hha", (135, 240), []),
    ("mid", "d", (37, 53), ["fusion.at=fc6"]),  # each stream's own fc6 head
]


@pytest.mark.parametrize(("fusion", "modality", "size", "more"), CASES)
def test_fast_path_gives_the_plain_values_and_gradients(fusion, modality, size, more):
    cfg = composed(f"fusion={fusion}", f"modality={modality}", "model.dropout=0", *more)
    torch.manual_seed(0)
    net = random_biases(build_model(cfg)).double().eval()
    inputs = [torch.randn(1, c, *size, dtype=torch.float64) for c in input_channels(cfg)]
    (plain, plain_grads), (fast, fast_grads) = both_paths(net, inputs)
    assert fast.shape == plain.shape == (1, 2, *size)
    torch.testing.assert_close(
        fast, plain, rtol=1e-12, atol=1e-12 * float(plain.detach().abs().max())
    )
    for g_fast, g_plain in zip(fast_grads, plain_grads, strict=True):
        torch.testing.assert_close(
            g_fast, g_plain, rtol=1e-10, atol=1e-10 * float(g_plain.abs().max())
        )


def test_trimmed_margins_are_exact_for_every_frame_size():
    """The band arithmetic (pooling phase, ceil mode, odd sizes, frames smaller than a pool
    cell) over every height 1..96 and a spread of widths."""
    torch.manual_seed(0)
    net = random_biases(FCN32s(2, 1 / 64)).double()
    with torch.no_grad():
        for h in range(1, 97):
            x = torch.randn(1, 2, h, 1 + (7 * h) % 61, dtype=torch.float64)
            plain = set_fast_path(net, False).features(x)
            fast = set_fast_path(net, True).features(x)
            assert fast.shape == plain.shape, h
            torch.testing.assert_close(fast, plain, rtol=1e-12, atol=1e-12, msg=f"height {h}")


CONVOLUTIONS = (torch.ops.aten.convolution.default, torch.ops.aten.mkldnn_convolution.default)


class ConvInputs(TorchDispatchMode):
    """The spatial shapes (or `what` else) of every convolution's input, in call order: the
    fast path calls some convolutions directly, past their modules' hooks."""

    def __init__(self, what=lambda x: tuple(x.shape[-2:])):
        super().__init__()
        self.what = what

    def __enter__(self):
        self.seen = []
        super().__enter__()
        return self.seen

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func in CONVOLUTIONS:
            self.seen.append(self.what(args[0]))
        return func(*args, **(kwargs or {}))


def test_the_margins_are_trimmed_where_they_cost_most():
    """At the cpu profile's 135 x 240 the first block works on 147 x 254 maps, not 333 x 438,
    and the full maps are back before block 4, where the frame's reach meets the border's."""
    net = FCN32s(3, 1 / 32)
    with torch.no_grad(), ConvInputs() as shapes:  # the fast path calls some convs directly
        net(torch.randn(1, 3, 135, 240))
    seen = dict(zip((getattr(net, name) for name in CONV_LAYERS), shapes, strict=True))
    assert seen[net.conv1_2] == (147, 254)
    assert seen[net.conv2_2] == (85, 139)  # full: 167 x 219
    assert seen[net.conv3_3] == (60, 86)  # full: 84 x 110
    assert seen[net.conv4_1] == (42, 55)  # the full pool3 map
    _, (top, bottom) = axis_plan(135, BLOCK_SHAPES)[0]
    assert (PAD - top, PAD - bottom) == (8, 6)  # of 100: the odd height keeps pool1's phase


def test_separable_upscore_is_the_transposed_convolution_cropped():
    up = Upscore().double()
    for shape, size in [((5, 8), (135, 240)), ((1, 1), (1, 1)), ((3, 2), (40, 20))]:
        score = torch.randn(2, 2, *shape, dtype=torch.float64)
        up.fast_path = False
        plain = up(score, size)
        up.fast_path = True
        torch.testing.assert_close(up(score, size), plain, rtol=1e-12, atol=1e-12)


def test_place_keeps_the_matmul_head_nchw():
    net = place(FCN32s(3, 1 / 32), "cpu", torch.channels_last)
    assert net.conv3_2.weight.is_contiguous(memory_format=torch.channels_last)
    assert not net.conv3_2.weight.is_contiguous()
    assert net.fc6.weight.is_contiguous() and net.score_fr.weight.is_contiguous()
    plain = place(set_fast_path(FCN32s(3, 1 / 32), False), "cpu", torch.channels_last)
    assert not plain.fc6.weight.is_contiguous()  # the plain conv reads it channels-last


def test_dropout_drops_the_same_units_on_every_path_and_layout():
    """Dropout draws its mask in memory order: the plain fc6 output is channels-last under
    `train.channels_last`, the fast path's is NCHW; both must drop the same units."""
    net = FCN32s(3, 1 / 32).train()
    x = torch.randn(1, 3, 40, 56)
    outs = []
    nchw, cl = torch.contiguous_format, torch.channels_last
    for fast, fmt in [(False, nchw), (False, cl), (True, cl), (True, nchw)]:
        place(set_fast_path(net, fast), "cpu", fmt)
        torch.manual_seed(0)
        with torch.no_grad():
            outs.append(net(x.contiguous(memory_format=fmt)))
    for out in outs[1:]:
        torch.testing.assert_close(out, outs[0], rtol=1e-4, atol=1e-4 * float(outs[0].abs().max()))


@pytest.mark.parametrize(
    ("fusion", "modality", "iterations"),
    [("none", "rgb", 8), pytest.param("mid", "hha", 20, marks=pytest.mark.slow)],
)
def test_fast_path_trains_to_the_plain_losses(fusion, modality, iterations):
    """With dropout on, as every profile trains: the plain loop (NCHW), channels-last, and the
    fast path give the same losses to float tolerance."""
    channels = [3] if fusion == "none" else [3, 3]
    losses = []
    for channels_last, fast in [(False, False), (True, False), (True, True)]:
        cfg = train_config(fusion, modality, 3, 1e-3, "adam")
        cfg.train.iterations, cfg.train.val_every = iterations, 4
        cfg.model.dropout = cfg.fusion.shared_dropout = 0.5
        cfg.train.fast_path, cfg.train.channels_last = fast, channels_last
        torch.manual_seed(0)
        net = build_model(cfg)
        how = TrainSettings.from_config(cfg)
        result = train(net, frames(0, 6, channels), frames(1, 2, channels), how, 0, progress=False)
        losses.append([loss for _, loss in result.train_history])
    for other in losses[1:]:
        torch.testing.assert_close(other, losses[0], rtol=1e-3, atol=0)


def test_a_layer_the_fast_path_does_not_fit_is_refused():
    net = FCN32s(3, 1 / 32)
    net.conv2_1.padding = (2, 2)
    with pytest.raises(ValueError, match=r"conv.*train.fast_path=false"):
        net(torch.randn(1, 3, 20, 20))
    assert set_fast_path(net, False)(torch.randn(1, 3, 20, 20)).shape == (1, 2, 20, 20)


def test_an_upscore_that_is_not_bilinear_runs_as_its_convolution():
    up = Upscore()
    with torch.no_grad():
        up.weight.mul_(torch.rand_like(up.weight))
    place(up, "cpu", torch.contiguous_format)
    score = torch.randn(1, 2, 5, 8)
    fast = up(score, (135, 240))
    up.fast_path = False
    torch.testing.assert_close(fast, up(score, (135, 240)))


def rows_of(n: int, plan) -> list[int]:
    """Which input row each output row of an `adjust` step is: the reference gather."""
    (bands, (top, bottom)), rows, at = plan, [], 0
    for (start, _), delta in zip(bands, (top, bottom), strict=True):
        rows += list(range(at, start)) + [start] * max(-delta, 0)
        at = start + max(delta, 0)
    return rows + list(range(at, n))


@pytest.mark.parametrize("fmt", [torch.contiguous_format, torch.channels_last])
def test_adjusted_maps_and_their_gradients_are_the_gathered_rows(fmt):
    """Every block boundary of the cpu profile's frame: `adjust` equals gathering the kept
    and copied rows, its gradient equals the gather's (a copied row gets the sum of its
    copies'), and both stay in the map's memory format (no copy in the pooling before)."""
    h, w = 135, 240
    rows, cols = axis_plan(h, BLOCK_SHAPES), axis_plan(w, BLOCK_SHAPES)
    checked = 0
    for k in range(1, len(rows)):
        (r_bands, r_step), (c_bands, c_step) = rows[k], cols[k]
        if r_step == c_step == (0, 0):
            continue
        n_r, n_c = r_bands[1][1] + 3, c_bands[1][1] + 3  # any map reaching past the bands
        torch.manual_seed(k)
        x = torch.randn(1, 5, n_r, n_c, dtype=torch.float64).contiguous(memory_format=fmt)
        x.requires_grad_()
        out = adjust(x, rows[k], cols[k], fmt)
        ref = x[:, :, rows_of(n_r, rows[k])][:, :, :, rows_of(n_c, cols[k])]
        torch.testing.assert_close(out, ref, rtol=0, atol=0)
        assert out.is_contiguous(memory_format=fmt)
        upstream = torch.randn_like(ref)
        (g,) = torch.autograd.grad(out, x, upstream)
        (g_ref,) = torch.autograd.grad(ref, x, upstream)
        torch.testing.assert_close(g, g_ref, rtol=1e-12, atol=1e-12)
        assert g.is_contiguous(memory_format=fmt)
        checked += 1
    assert checked >= 3  # blocks 2 and 3 cut, block 4 puts back


@pytest.mark.slow  # 9 s; bf16 is not the default
def test_amp_trains_in_bfloat16_on_cpu_and_keys_the_pretrained_cache():
    """`train.amp=true` on CPU: bf16 autocast reaches the convolutions, the losses stay near
    fp32's (other rounding, same net), and a pretrained net made so is cached apart."""
    seen = []
    losses = []
    for amp in (False, True):
        cfg = train_config("none", "rgb", 3, 1e-3, "adam")
        cfg.train.amp = amp
        torch.manual_seed(0)
        net = build_model(cfg)
        how = TrainSettings.from_config(cfg)
        with ConvInputs(lambda x: x.dtype) as dtypes:
            result = train(net, frames(0, 6, [3]), frames(1, 2, [3]), how, 0, progress=False)
        seen += [(amp, dtype) for dtype in dtypes]
        losses.append([loss for _, loss in result.train_history])
    assert {dtype for amp, dtype in seen if amp} == {torch.bfloat16}
    assert {dtype for amp, dtype in seen if not amp} == {torch.float32}
    torch.testing.assert_close(losses[1], losses[0], rtol=0.05, atol=0)
    assert losses[1] != losses[0]
    cfg = composed("train.amp=true")
    assert spec(cfg, "rgb")["amp"] and not spec(composed(), "rgb")["amp"]


@pytest.mark.parametrize(("avx512_bf16", "amx", "warned"), [(0, 0, 1), (1, 0, 0), (0, 1, 0)])
def test_amp_on_a_cpu_without_native_bf16_warns(monkeypatch, avx512_bf16, amx, warned):
    """An AVX-512 CPU without AVX512-BF16 or AMX (Skylake to Ice Lake) emulates bf16, slower
    than fp32; oneDNN's own check says yes there, so the CPU's flags decide."""
    import warnings

    import trip_exp.training.loop as training

    monkeypatch.setattr(training.platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: True)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: bool(avx512_bf16))
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: bool(amx))
    training._check_cpu_bf16.cache_clear()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        training.autocast(torch.device("cpu"), True)
        training.autocast(torch.device("cpu"), True)  # once per process
    training._check_cpu_bf16.cache_clear()
    messages = [str(w.message) for w in caught if "without native bfloat16" in str(w.message)]
    assert len(messages) == warned
