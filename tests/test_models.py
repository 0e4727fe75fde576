"""The 11 approaches' nets and TripNet: shapes, parameter counts, gating, weight import."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import torch
from helpers import composed

from trip_exp.approaches import build_model, get, input_channels
from trip_exp.approaches.__main__ import main as summary_main
from trip_exp.approaches.early import EarlyFusion
from trip_exp.approaches.late_overlay import LateOverlay, overlay
from trip_exp.approaches.late_prop import LateProportional, mixdcnn
from trip_exp.approaches.mid import MidFusion
from trip_exp.approaches.tripnet import TripNet
from trip_exp.config import ConfigError, options
from trip_exp.models import FCN32s, WeightsError
from trip_exp.models.weights import initialise, load_checkpoint, read_caffemodel
from trip_exp.models.weights import main as weights_main

APPROACHES = [(f, m) for f in options("fusion") for m in get(f).modalities]
WIDTH = 1 / 32


@pytest.mark.parametrize(("fusion", "modality"), APPROACHES)
@pytest.mark.parametrize("size", [(37, 53), (64, 96)])
def test_every_approach_gives_two_scores_per_pixel(fusion, modality, size):
    cfg = composed(f"fusion={fusion}", f"modality={modality}")
    torch.manual_seed(0)
    net = build_model(cfg).eval()
    inputs = [torch.randn(2, c, *size) for c in input_channels(cfg)]
    if getattr(net, "takes_depth_valid", False):  # where depth was recorded
        inputs.append(torch.rand(2, *size) > 0.3)
    with torch.no_grad():
        out = net(*inputs)
    assert out.shape == (2, 2, *size)
    assert torch.isfinite(out).all()


def test_mid_fusion_at_fc6_has_its_own_fc6_per_stream():
    pool5 = MidFusion("hha", 3, WIDTH, at="pool5")
    fc6 = MidFusion("hha", 3, WIDTH, at="fc6")
    assert hasattr(pool5, "fc6") and not hasattr(pool5.rgb, "fc6")
    assert hasattr(fc6.rgb, "fc6") and hasattr(fc6.hha, "fc6") and not hasattr(fc6, "fc6")
    assert fc6.fc7.in_channels == 2 * fc6.rgb.fc6.out_channels  # the 8192 of the paper's code
    out = fc6(torch.randn(1, 3, 40, 40), torch.randn(1, 3, 40, 40))
    assert out.shape == (1, 2, 40, 40)


def test_colour_net_at_width_one_has_the_papers_parameter_count():
    with torch.device("meta"):
        net = FCN32s(3, width=1.0)
    trainable = sum(p.numel() for p in net.parameters() if p.requires_grad)
    assert trainable == 134_268_738
    assert not net.upscore.weight.requires_grad
    assert net.conv1_1.padding == (100, 100) and net.pool1.ceil_mode
    assert net.fc6.kernel_size == (7, 7) and net.fc7.kernel_size == (1, 1)


def test_upscore_is_bilinear_and_crops_at_19():
    net = FCN32s(3, WIDTH)
    k = net.upscore.weight
    assert torch.equal(k[0, 1], torch.zeros(64, 64))
    assert k[0, 0, 31, 31] == pytest.approx((1 - 0.5 / 32) ** 2)
    # A constant score map upsamples to the same constant away from the borders.
    up = net.upscore(torch.ones(1, 2, 6, 6), (100, 100))
    assert up.shape == (1, 2, 100, 100)
    assert torch.allclose(up[:, :, 20:80, 20:80], torch.ones(1, 2, 60, 60))


def test_mixdcnn_gate_matches_a_hand_computation():
    z1 = torch.tensor([[[1.0, 2.0], [0.0, -1.0]], [[3.0, 0.0], [0.5, -2.0]]])[None]  # 1,2,2,2
    z2 = torch.tensor([[[0.0, 4.0], [1.0, 1.0]], [[-1.0, 1.0], [2.0, 0.0]]])[None]
    fused, gate = mixdcnn([z1, z2])
    c1 = np.array([[3.0, 2.0], [0.5, -1.0]])  # max over the two classes
    c2 = np.array([[0.0, 4.0], [2.0, 1.0]])
    a1 = np.exp(c1) / (np.exp(c1) + np.exp(c2))
    np.testing.assert_allclose(gate[0, 0].numpy(), a1, rtol=1e-6)
    np.testing.assert_allclose(gate[1, 0].numpy(), 1 - a1, rtol=1e-6)
    expected = a1 * z1[0].numpy() + (1 - a1) * z2[0].numpy()
    np.testing.assert_allclose(fused[0].numpy(), expected, rtol=1e-6)


def test_late_prop_trains_both_streams_through_the_gate():
    net = LateProportional("d", 1, WIDTH)
    fused, gate = net(torch.randn(1, 3, 32, 32), torch.randn(1, 1, 32, 32), return_gate=True)
    assert gate.shape == (2, 1, 32, 32)
    assert torch.allclose(gate.sum(0), torch.ones(1, 32, 32))
    fused.sum().backward()
    assert net.rgb.score_fr.weight.grad.abs().sum() > 0
    assert net.d.score_fr.weight.grad.abs().sum() > 0


def test_overlay_adds_where_depth_was_recorded():
    colour = np.array([0.2, 0.8, 0.6])
    second = np.array([0.6, 0.4, 0.9])
    valid = np.array([True, True, False])
    np.testing.assert_allclose(overlay(colour, second, valid), [0.4, 0.6, 0.6])
    # Adding the class scores: log-odds add.
    scores = overlay(colour, second, valid, combine="scores")
    lo = np.log(colour / (1 - colour)) + np.log(second / (1 - second))
    np.testing.assert_allclose(scores[:2], 1 / (1 + np.exp(-lo[:2])))
    assert scores[2] == 0.6
    net = LateOverlay("hha", 3, WIDTH).eval()
    x, y = torch.randn(1, 3, 24, 24), torch.randn(1, 3, 24, 24)
    mask = torch.zeros(1, 24, 24, dtype=torch.bool)
    with torch.no_grad():
        out = net(x, y, mask)
        alone = torch.softmax(net.rgb(x), 1)
    assert torch.allclose(torch.softmax(out, 1), alone, atol=1e-5)


def test_tripnet_paints_region_scores_into_pixels():
    net = TripNet(3, WIDTH, region=0.5, overlap=0.5, crop=67).eval()
    side, stride, hp, wp = net.grid(40, 70)
    assert (side, stride) == (20, 10) and (hp - side) % stride == 0 and hp >= 40 and wp >= 70
    with torch.no_grad():
        out = net(torch.randn(1, 3, 40, 70))
    assert out.shape == (1, 2, 40, 70)


def test_tripnet_corner_pixel_equals_its_single_region():
    torch.manual_seed(1)
    net = TripNet(3, WIDTH, region=0.5, overlap=0.5, crop=67).eval()
    x = torch.randn(1, 3, 40, 60)
    with torch.no_grad():
        out = net(x)
        corner = net.classify(
            torch.nn.functional.interpolate(x[:, :, :20, :20], size=(67, 67), mode="bilinear")
        )
    assert torch.allclose(out[0, :, 0, 0], corner[0], atol=1e-5)
    assert torch.allclose(out[0, :, 5, 5], corner[0], atol=1e-5)


# --- weights -------------------------------------------------------------------------------


def checkpoint_of(in_channels: int, seed: int) -> dict[str, torch.Tensor]:
    """A stand-in for a NYUDv2 net: Caffe layer names, a 40-class score layer."""
    torch.manual_seed(seed)
    net = FCN32s(in_channels, WIDTH)
    state = {k: v for k, v in net.state_dict().items() if not k.startswith(("score", "upscore"))}
    state["score_fr.weight"] = torch.randn(40, net.fc7.out_channels, 1, 1)
    state["score_fr.bias"] = torch.randn(40)
    return state


@pytest.fixture
def nets(tmp_path):
    paths = {}
    for name, seed in (("rgb", 1), ("hha", 2)):
        paths[name] = tmp_path / f"{name}.pt"
        torch.save(checkpoint_of(3, seed), paths[name])
    return paths


def test_single_streams_load_their_nets_and_keep_a_fresh_score(nets):
    colour, hha = (torch.load(nets[k]) for k in ("rgb", "hha"))
    weights = {"rgb": str(nets["rgb"]), "hha": str(nets["hha"])}
    net = FCN32s(3, WIDTH, source="rgb")
    fresh = net.score_fr.weight.clone()
    initialise(net, weights)
    assert torch.equal(net.fc7.weight, colour["fc7.weight"])
    assert torch.equal(net.score_fr.weight, fresh)
    depth = FCN32s(1, WIDTH, source="hha")
    initialise(depth, weights)
    assert torch.allclose(depth.conv1_1.weight, hha["conv1_1.weight"].mean(1, keepdim=True))
    assert torch.equal(depth.conv5_3.weight, hha["conv5_3.weight"])


@pytest.mark.parametrize("second", [1, 3])
def test_early_fusion_first_layer_in_each_mode(nets, second):
    colour, hha = (torch.load(nets[k]) for k in ("rgb", "hha"))
    weights = {"rgb": str(nets["rgb"]), "hha": str(nets["hha"])}
    w_rgb, w_hha = colour["conv1_1.weight"], hha["conv1_1.weight"]
    w_hha = w_hha.mean(1, keepdim=True) if second == 1 else w_hha
    for mode in ("paper", "code", "caffe_mean"):
        net = EarlyFusion(second, WIDTH)
        initialise(net, weights, early_init=mode)
        w, b = net.conv1_1.weight, net.conv1_1.bias
        assert torch.equal(w[:, :3], w_rgb), mode
        if mode == "caffe_mean":
            expected = w_rgb.mean(1, keepdim=True).expand(-1, second, -1, -1)
            assert torch.allclose(w[:, 3:], expected)
            assert torch.equal(b, colour["conv1_1.bias"])
        else:
            assert torch.allclose(w[:, 3:], w_hha), mode
            bias = colour["conv1_1.bias"]
            if mode == "paper":
                bias = (bias + hha["conv1_1.bias"]) / 2
            assert torch.allclose(b, bias), mode
        assert torch.equal(net.conv2_1.weight, colour["conv2_1.weight"])  # rest from colour


def test_mid_and_late_streams_come_from_their_own_nets(nets):
    colour, hha = (torch.load(nets[k]) for k in ("rgb", "hha"))
    weights = {"rgb": str(nets["rgb"]), "hha": str(nets["hha"])}
    mid = MidFusion("hha", 3, WIDTH)
    shared = mid.fc6.weight.clone()
    initialise(mid, weights)
    assert torch.equal(mid.rgb.conv3_1.weight, colour["conv3_1.weight"])
    assert torch.equal(mid.hha.conv3_1.weight, hha["conv3_1.weight"])
    assert torch.equal(mid.fc6.weight, shared)  # shared layers trained from scratch
    late = LateProportional("hha", 3, WIDTH)
    initialise(late, weights)
    assert torch.equal(late.hha.fc7.weight, hha["fc7.weight"])
    assert torch.equal(late.rgb.fc6.bias, colour["fc6.bias"])


def test_tripnet_starts_from_its_own_pretrained_net_with_a_fresh_classifier(
    tmp_path, nets, caplog, monkeypatch
):
    """TripNet's twin-pretrained AlexNet (13 room classes, `model.weights.tripnet`) gives
    every layer but fc8, and says so once; the colour FCN's file beside it is not read, an
    FCN-32s file under TripNet's key is refused by name, and no file means msra."""
    from trip_exp.models import weights

    monkeypatch.setattr(weights, "_said", set())
    cfg = composed("model=tripnet", "model.init=weights")
    torch.manual_seed(5)
    pretrained = TripNet(3, float(cfg.model.width), n_classes=13)
    path = tmp_path / "tripnet-rgb.pt"
    torch.save(pretrained.state_dict(), path)
    with caplog.at_level("INFO"):
        for _ in range(2):  # two folds
            torch.manual_seed(0)
            net = build_model(cfg, {"rgb": str(nets["rgb"]), "tripnet": str(path)})
    for layer in TripNet.transplanted:
        assert torch.equal(getattr(net, layer).weight, getattr(pretrained, layer).weight), layer
    said = [r.message for r in caplog.records if "layers from" in r.message]
    assert said == [f"net: 7 layers from {path}"]
    assert net.fc8.out_features == 2
    torch.manual_seed(0)
    fresh = build_model(cfg, {})
    assert torch.equal(net.fc8.weight, fresh.fc8.weight)  # the classifier: the seed's msra
    assert not torch.equal(net.conv1.weight, fresh.conv1.weight)
    no_layer = r"model\.weights\.tripnet .*rgb\.pt.* no layer conv1\.weight"
    with pytest.raises(WeightsError, match=no_layer):
        build_model(cfg, {"tripnet": str(nets["rgb"])})


def test_each_net_reads_only_its_own_weights_keys():
    """One command line names every net of a multirun (dvc.yaml's table2 stage); each
    approach's `checkpoint_files` keeps the keys its streams read, so its tags and resume
    key name no file it never read."""
    from trip_exp.approaches import checkpoint_files

    named = [f"model.weights.{k}={k}.pt" for k in ("rgb", "hha", "d", "tripnet")]
    files = {
        a: checkpoint_files(composed("model.init=weights", *named, *o))
        for a, o in {
            "tripnet": ["model=tripnet"],
            "none_rgb": ["fusion=none", "modality=rgb"],
            "none_d": ["fusion=none", "modality=d", "model.depth_from=d"],
            "mid_hha": ["fusion=mid", "modality=hha"],
            "early_d": ["fusion=early", "modality=d", "model.depth_from=hha"],
        }.items()
    }
    assert files == {
        "tripnet": {"tripnet": "tripnet.pt"},
        "none_rgb": {"rgb": "rgb.pt"},
        "none_d": {"d": "d.pt"},
        "mid_hha": {"rgb": "rgb.pt", "hha": "hha.pt"},
        "early_d": {"rgb": "rgb.pt", "hha": "hha.pt"},
    }


def test_missing_weights_file_names_the_key(tmp_path):
    with pytest.raises(WeightsError, match=r"model\.weights\.hha: no such file .*nope\.pt"):
        initialise(FCN32s(3, WIDTH, source="hha"), {"hha": str(tmp_path / "nope.pt")})


def test_shape_mismatch_names_the_layers(nets):
    with pytest.raises(WeightsError, match=r"model\.weights\.rgb .*conv1_1\.weight") as err:
        initialise(FCN32s(3, 2 * WIDTH), {"rgb": str(nets["rgb"])})
    assert "model.width=1" in str(err.value)


def test_what_initialise_did_is_said_once_per_process(caplog, monkeypatch, nets):
    from trip_exp.models import weights

    monkeypatch.setattr(weights, "_said", set())
    with caplog.at_level("INFO"):
        done = initialise(FCN32s(3, WIDTH), {"rgb": None, "hha": None})
        initialise(FCN32s(3, WIDTH), {})  # a second fold: not said again
        loaded = initialise(FCN32s(3, WIDTH), {"rgb": str(nets["rgb"])})
        initialise(FCN32s(3, WIDTH), {"rgb": str(nets["rgb"])})  # nor the weights it loads
    assert done == ["model.weights: no checkpoint configured, random initialisation (msra)"]
    assert sum("msra" in r.message for r in caplog.records) == 1
    assert [r.message for r in caplog.records if "layers from" in r.message] == loaded


# Caffe's wire format, written independently of the reader under test.
def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte, n = n & 0x7F, n >> 7
        out.append(byte | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _field(number: int, payload: bytes) -> bytes:
    return _varint(number << 3 | 2) + _varint(len(payload)) + payload


def _blob(array: np.ndarray, legacy: bool) -> bytes:
    if legacy:  # num/channels/height/width varints, unpacked repeated floats
        dims = list(array.shape) if array.ndim == 4 else [1, 1, 1, array.size]
        pairs = zip((1, 2, 3, 4), dims, strict=True)
        head = b"".join(_varint(f << 3) + _varint(d) for f, d in pairs)
        data = b"".join(_varint(5 << 3 | 5) + struct.pack("<f", v) for v in array.ravel())
        return head + data
    shape = _field(1, b"".join(_varint(d) for d in array.shape))  # packed dims
    return _field(7, shape) + _field(5, array.astype("<f4").tobytes())


def write_caffemodel(path, state: dict[str, torch.Tensor], legacy_layers=()):
    net = _field(1, b"tiny_fcn")
    layers = sorted({k.rsplit(".", 1)[0] for k in state})
    for name in layers:
        legacy = name in legacy_layers
        blobs = [state[f"{name}.weight"].numpy()]
        if f"{name}.bias" in state:
            blobs.append(state[f"{name}.bias"].numpy())
        if legacy:  # V1LayerParameter: 4 name, 5 type (enum), 6 blobs
            body = _field(4, name.encode()) + _varint(5 << 3) + _varint(4)
            body += b"".join(_field(6, _blob(b, True)) for b in blobs)
            net += _field(2, body)
        else:  # LayerParameter: 1 name, 2 type, 7 blobs
            body = _field(1, name.encode()) + _field(2, b"Convolution")
            body += b"".join(_field(7, _blob(b, False)) for b in blobs)
            net += _field(100, body)
    path.write_bytes(net)


def test_caffemodel_round_trip(tmp_path, capsys):
    state = checkpoint_of(3, 5)
    path = tmp_path / "tiny.caffemodel"
    write_caffemodel(path, state, legacy_layers=("conv1_2",))
    layers = read_caffemodel(path)
    assert set(layers) == {k.rsplit(".", 1)[0] for k in state}
    loaded = load_checkpoint(path)
    assert loaded.keys() == state.keys()
    for k, v in state.items():
        assert torch.equal(loaded[k], v), k
    # The converter writes a state dict that loads with weights_only and initialises a net.
    out = tmp_path / "tiny.pt"
    assert weights_main(["convert", str(path), str(out)]) == 0
    assert "tensors" in capsys.readouterr().out
    net = FCN32s(3, WIDTH)
    initialise(net, {"rgb": str(out)})
    assert torch.equal(net.conv1_2.weight, state["conv1_2.weight"])


def test_corrupt_caffemodel_is_a_clear_error(tmp_path):
    path = tmp_path / "cut.caffemodel"
    write_caffemodel(path, checkpoint_of(3, 5))
    path.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(WeightsError, match="cut.caffemodel: not a readable Caffe model"):
        read_caffemodel(path)


# --- summary -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "overrides",
    [[f"fusion={f}", f"modality={m}"] for f, m in APPROACHES] + [["model=tripnet"]],
)
def test_summary_json(overrides, capsys):
    assert summary_main(["summary", *overrides, "profile=smoke", "--input", "40", "56"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["output_shape"] == [1, 2, 40, 56]
    assert info["params_trainable"] > 0
    streams = 1 if "fusion=none" in overrides or overrides == ["model=tripnet"] else 2
    assert len(info["input_channels"]) == streams


def test_summary_rejects_tripnet_with_fusion(capsys):
    assert summary_main(["summary", "model=tripnet", "fusion=early", "modality=hha"]) == 2
    assert "model=tripnet" in capsys.readouterr().err


def test_check_approach_rejects_tripnet_with_hha():
    from trip_exp.approaches import check_approach

    with pytest.raises(ConfigError, match="tripnet"):
        check_approach("none", "hha", "tripnet")
