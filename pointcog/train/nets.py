"""The torch definitions of the shipped nets (training only; run time uses their ONNX exports)."""

from __future__ import annotations

import logging
from collections.abc import Callable

import torch
from torch import nn

logger = logging.getLogger(__name__)


def _bias(layer: nn.Module) -> torch.Tensor:
    """``layer``'s bias (every conv, linear and BatchNorm this code sets one of has it; torch types it optional)."""
    b = getattr(layer, "bias", None)
    if not isinstance(b, torch.Tensor):
        raise ValueError(f"{type(layer).__name__} has no bias")
    return b


def _running_stats(bn: nn.BatchNorm2d) -> tuple[torch.Tensor, torch.Tensor]:
    """A BatchNorm's running mean and variance (every BatchNorm here tracks them; torch types them optional)."""
    if bn.running_mean is None or bn.running_var is None:
        raise ValueError("a BatchNorm2d without running statistics (track_running_stats=False)")
    return bn.running_mean, bn.running_var


def conv_bn(cin: int, cout: int, stride: int = 1, k: int = 3) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, k // 2, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def dws(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """Depthwise-separable 3x3 conv: depthwise + BN + ReLU, pointwise + BN + ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cin, 3, stride, 1, groups=cin, bias=False),
        nn.BatchNorm2d(cin),
        nn.ReLU(inplace=True),
        nn.Conv2d(cin, cout, 1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


class CenterNet(nn.Module):
    """Encoder to stride 16 (or 32), top-down path back to stride 4, head: [sigmoid heat, off_x, off_y, log_w, log_h].

    ``head``: "conv", a full 3x3 conv before the 1x1 output (at stride 4 on a 256 crop that conv is half the
    hand net's multiply-adds), or "dws", a depthwise 3x3 + pointwise 1x1 in its place (about a ninth of its cost)."""

    def __init__(
        self, widths: tuple[int, ...] = (16, 32, 64, 96), deep: bool = False, size_prior: float = 30.0, head: str = "conv"
    ) -> None:
        super().__init__()
        w1, w2, w3, w4 = widths
        self.widths = (w1, w2, w3, w4)
        self.stem = conv_bn(3, w1, 2)  # /2
        self.s4 = nn.Sequential(dws(w1, w2, 2), dws(w2, w2))  # /4
        self.s8 = nn.Sequential(dws(w2, w3, 2), dws(w3, w3))  # /8
        self.s16 = nn.Sequential(dws(w3, w4, 2), dws(w4, w4), dws(w4, w4))  # /16
        self.deep = deep
        if deep:
            self.s32 = nn.Sequential(dws(w4, w4, 2), dws(w4, w4))  # /32
            self.lat32 = nn.Conv2d(w4, w4, 1)
        self.lat16 = nn.Conv2d(w4, w3, 1)
        self.fuse8 = dws(w3, w3)
        self.lat8 = nn.Conv2d(w3, w2, 1)
        self.fuse4 = dws(w2, w2)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        if head == "conv":
            self.head = nn.Sequential(nn.Conv2d(w2, w2, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(w2, 5, 1))
        elif head == "dws":
            self.head = nn.Sequential(
                nn.Conv2d(w2, w2, 3, 1, 1, groups=w2),
                nn.ReLU(inplace=True),
                nn.Conv2d(w2, w2, 1),
                nn.ReLU(inplace=True),
                nn.Conv2d(w2, 5, 1),
            )
        else:
            raise ValueError(f"CenterNet head must be 'conv' or 'dws', not {head!r}")
        self.head_kind = head
        with torch.no_grad():
            b = _bias(self.head[-1])
            b.zero_()
            b[0] = -4.0  # focal-loss prior
            b[3] = b[4] = float(torch.log(torch.tensor(size_prior)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x4 = self.s4(self.stem(x))
        x8 = self.s8(x4)
        x16 = self.s16(x8)
        if self.deep:
            x16 = x16 + self.up(self.lat32(self.s32(x16)))
        y8 = self.fuse8(x8 + self.up(self.lat16(x16)))
        y4 = self.fuse4(x4 + self.up(self.lat8(y8)))
        o = self.head(y4)
        return torch.cat([torch.sigmoid(o[:, :1]), o[:, 1:]], dim=1)


def crop_trunk(widths: tuple[int, ...], cin: int = 3) -> nn.Sequential:
    """The small-crop encoder of GestureNet and RefineNet: conv stem, four depthwise-separable stages, stride 16."""
    w1, w2, w3, w4 = widths
    return nn.Sequential(conv_bn(cin, w1, 2), dws(w1, w2, 2), dws(w2, w2), dws(w2, w3, 2), dws(w3, w3), dws(w3, w4, 2), dws(w4, w4))


class GestureNet(nn.Module):
    """Hand crop (cin x 64 x 64: RGB, or RGB plus a depth plane) -> P(pointing): conv stem, four depthwise-separable
    stages with BN, global pooling."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96), cin: int = 3) -> None:
        super().__init__()
        self.cin = cin
        self.features = crop_trunk(widths, cin)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.drop = nn.Dropout(0.2)
        self.fc = nn.Linear(widths[-1], 1)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.drop(torch.flatten(self.pool(self.features(x)), 1)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x))


def widen_stem(net: GestureNet | RefineNet, cin: int) -> None:
    """Give ``net``'s stem ``cin`` input channels; the new channels' weights start at zero, so the net computes
    what it did before (an RGB net warm-starting an RGB-D one)."""
    old = net.features[0][0]
    if not isinstance(old, nn.Conv2d) or cin < old.in_channels:
        raise ValueError(f"cannot widen a stem of {getattr(old, 'in_channels', None)} input channels to {cin}")
    new = nn.Conv2d(cin, old.out_channels, old.kernel_size, old.stride, old.padding, bias=False)
    with torch.no_grad():
        new.weight.zero_()
        new.weight[:, : old.in_channels] = old.weight
    net.features[0][0] = new
    net.cin = cin


class RefineNet(nn.Module):
    """Candidate crop (cin x side x side: RGB, or RGB plus a depth plane; 64 by default) -> [logit P(hand), four
    edge corrections]: the GestureNet trunk to stride 16, then the whole (side/16)^2 map (not pooled: where the
    hand's edges lie is the answer) through two linear layers."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96), side: int = 64, cin: int = 3) -> None:
        super().__init__()
        self.cin = cin
        self.features = crop_trunk(widths, cin)
        self.fc = nn.Sequential(nn.Linear(widths[-1] * (side // 16) ** 2, 64), nn.ReLU(inplace=True), nn.Linear(64, 5))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(torch.flatten(self.features(x), 1))


def export_onnx(model: nn.Module, example: torch.Tensor, path: str, dynamic_batch: bool = True) -> None:
    """Export with the TorchScript exporter (one self-contained .onnx file, no external .onnx.data)."""
    model.eval()
    axes = {"input": {0: "batch"}, "output": {0: "batch"}} if dynamic_batch else None
    torch.onnx.export(
        model, (example,), path, input_names=["input"], output_names=["output"], opset_version=17, dynamic_axes=axes, dynamo=False
    )


def load_onnx_weights(net: nn.Module, onnx_path: str, example: torch.Tensor, atol: float = 1e-4) -> nn.Module:
    """Warm start ``net`` from one of its own ONNX exports (the shipped models carry no .pt files).

    The exporter folds every BatchNorm into the conv before it, so each conv takes the folded weight and
    bias and its BatchNorm becomes the identity (mean 0, var 1 - eps, scale 1, shift 0). Such a net must be
    fine-tuned with its BatchNorms frozen (:func:`freeze_batchnorm`): batch statistics would undo the
    folding. Convs are matched to the graph's Conv nodes in execution order, by shape; the imported net is
    checked against onnxruntime on ``example`` and a mismatch raises.
    """
    import onnx
    from onnx import numpy_helper

    model = onnx.load(onnx_path)
    init = {i.name: numpy_helper.to_array(i) for i in model.graph.initializer}
    convs = [n for n in model.graph.node if n.op_type == "Conv"]
    gemms = [n for n in model.graph.node if n.op_type == "Gemm"]
    mods = list(net.modules())
    torch_convs = [m for m in mods if isinstance(m, nn.Conv2d)]
    torch_linears = [m for m in mods if isinstance(m, nn.Linear)]
    if len(convs) != len(torch_convs) or len(gemms) != len(torch_linears):
        raise ValueError(
            f"{onnx_path}: {len(convs)} Conv / {len(gemms)} Gemm nodes, the net has "
            f"{len(torch_convs)} / {len(torch_linears)}: not an export of this architecture"
        )
    following_bn: dict[int, nn.BatchNorm2d] = {}
    for a, b in zip(mods, mods[1:]):
        if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
            following_bn[id(a)] = b
    with torch.no_grad():
        for node, conv in zip(convs, torch_convs):
            w = init[node.input[1]]
            if tuple(w.shape) != tuple(conv.weight.shape):
                raise ValueError(f"{onnx_path}: conv {node.name} has weights {w.shape}, the net expects {tuple(conv.weight.shape)}")
            conv.weight.copy_(torch.from_numpy(w.copy()))
            bias = torch.from_numpy(init[node.input[2]].copy()) if len(node.input) > 2 else None
            bn = following_bn.get(id(conv))
            if bn is not None:
                mean, var = _running_stats(bn)
                mean.zero_()
                var.fill_(1.0 - bn.eps)
                bn.weight.fill_(1.0)
                bn_bias = _bias(bn)
                bn_bias.copy_(bias if bias is not None else torch.zeros_like(bn_bias))
            elif bias is not None:
                _bias(conv).copy_(bias)
        for node, lin in zip(gemms, torch_linears):
            w = init[node.input[1]]
            trans_b = next((a.i for a in node.attribute if a.name == "transB"), 0)
            lin.weight.copy_(torch.from_numpy((w if trans_b else w.T).copy()))
            lin.bias.copy_(torch.from_numpy(init[node.input[2]].copy()))
    check_against_onnx(net, onnx_path, example, atol)
    return net


def check_against_onnx(net: nn.Module, onnx_path: str, example: torch.Tensor, atol: float = 1e-4) -> None:
    """Raise unless ``net`` (in eval mode) and onnxruntime on ``onnx_path`` agree on ``example`` to ``atol``."""
    import numpy as np
    import onnxruntime as ort

    net.eval()
    with torch.no_grad():
        ours = net(example).numpy()
    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    theirs = sess.run(None, {sess.get_inputs()[0].name: example.numpy()})[0]
    err = float(np.max(np.abs(ours - theirs)))
    if err > atol:
        raise ValueError(f"{onnx_path}: the imported weights differ from onnxruntime's output by {err:.2e} (> {atol})")


def freeze_batchnorm(net: nn.Module) -> None:
    """Put every BatchNorm in eval mode (fixed statistics; scale and shift stay trainable): call after each
    ``net.train()`` of a net warm-started from ONNX."""
    for m in net.modules():
        if isinstance(m, nn.BatchNorm2d):
            m.eval()


def _like(net: CenterNet, head: str, deep: bool | None = None) -> CenterNet:
    """A CenterNet of ``net``'s widths with another head (and, given ``deep``, another depth)."""
    return CenterNet(net.widths, deep=net.deep if deep is None else deep, head=head)


def _conv_count(net: nn.Module) -> int:
    return sum(isinstance(m, nn.Conv2d) for m in net.modules())


def _onnx_conv_count(path: str) -> int:
    import onnx

    return sum(n.op_type == "Conv" for n in onnx.load(path).graph.node)


def _folded(net: nn.Module) -> bool:
    """Whether every BatchNorm holds the identity statistics :func:`load_onnx_weights` gives them."""
    bns = [m for m in net.modules() if isinstance(m, nn.BatchNorm2d)]
    return bool(bns) and all(bool((mean == 0).all()) and bool((var == 1.0 - m.eps).all()) for m in bns for mean, var in [_running_stats(m)])


def _grow_from_onnx(net: CenterNet, onnx_file: str, example: torch.Tensor, name: str, log: Callable[[str], None] = logger.info) -> None:
    """Warm start a CenterNet from the export of a smaller one: the same widths with a "conv" head and/or
    without the stride-32 context (``deep``). Everything the two share is imported; a new "dws" head keeps
    its fresh layers but the 1x1 output layer, which takes the old one's; a new stride-32 branch starts with
    its lateral 1x1 at zero, so, with the same head, the grown net computes exactly what the export did."""
    n_onnx = _onnx_conv_count(onnx_file)
    olds = [_like(net, head, deep) for deep in dict.fromkeys((net.deep, False)) for head in dict.fromkeys((net.head_kind, "conv"))]
    old = next((o for o in olds if _conv_count(o) == n_onnx), None)
    if old is None:
        raise ValueError(f"{onnx_file}: {n_onnx} Conv nodes, not an export of this net or of a smaller one it can grow from")
    load_onnx_weights(old, onnx_file, example)  # checks the import against onnxruntime
    state = old.state_dict()
    if old.head_kind != net.head_kind:
        out_old, out_new = f"head.{len(old.head) - 1}.", f"head.{len(net.head) - 1}."
        state = {k.replace(out_old, out_new): v for k, v in state.items() if not k.startswith("head.") or k.startswith(out_old)}
    missing = net.load_state_dict(state, strict=False).missing_keys
    if net.deep and not old.deep:
        with torch.no_grad():
            net.lat32.weight.zero_()
            _bias(net.lat32).zero_()
        for m in net.s32.modules():  # the identity statistics of the folded rest, so freezing keeps them
            if isinstance(m, nn.BatchNorm2d):
                _running_stats(m)[1].fill_(1.0 - m.eps)
    grown = sorted({k.rsplit(".", 2)[0] if k.startswith("s32") else k.rsplit(".", 1)[0] for k in missing})
    log(
        f"[{name}] warm start from {onnx_file} (head {old.head_kind}, deep {old.deep}) grown to head {net.head_kind}, "
        f"deep {net.deep}: fresh {', '.join(grown)}; folded BatchNorms, kept frozen"
    )
    if old.head_kind == net.head_kind:
        check_against_onnx(net, onnx_file, example)


def warm_start(net: nn.Module, folder: str, name: str, example: torch.Tensor, log: Callable[[str], None] = logger.info) -> bool:
    """Load ``folder/name.pt`` (an earlier run's weights) or else ``folder/name.onnx`` (a shipped model, e.g.
    ``assets/models``); returns True when the BatchNorms must stay frozen (the ONNX case). A :class:`CenterNet`
    can start from the export of a smaller one, a "conv"-head or a not-``deep`` net of its widths
    (:func:`_grow_from_onnx`)."""
    from pathlib import Path

    pt, onnx_file = Path(folder) / f"{name}.pt", Path(folder) / f"{name}.onnx"
    if not pt.exists() and onnx_file.exists() and isinstance(net, CenterNet) and _onnx_conv_count(str(onnx_file)) != _conv_count(net):
        _grow_from_onnx(net, str(onnx_file), example, name, log)
        return True
    if pt.exists():
        net.load_state_dict(torch.load(str(pt), weights_only=True))
        frozen = _folded(net)  # weights that came from an ONNX import stay folded
        log(f"[{name}] warm start from {pt}" + (" (folded BatchNorms, kept frozen)" if frozen else ""))
        return frozen
    if onnx_file.exists():
        load_onnx_weights(net, str(onnx_file), example)
        log(f"[{name}] warm start from {onnx_file} (folded BatchNorms, kept frozen)")
        return True
    raise FileNotFoundError(f"--init {folder}: neither {pt.name} nor {onnx_file.name} is there")


def view_trunk(cin: int, widths: tuple[int, ...]) -> nn.Sequential:
    """One view's encoder for DirectionNet: conv stem, depthwise-separable stages to stride 16 (4x4 from 64)."""
    w1, w2, w3, w4 = widths
    return nn.Sequential(
        conv_bn(cin, w1, 2), dws(w1, w2, 2), dws(w2, w2), dws(w2, w3, 2), dws(w3, w3), dws(w3, w4, 2), dws(w4, w4), conv_bn(w4, 32, 1, 1)
    )


class DirectionNet(nn.Module):
    """Two hand views (fine and context, 5 x 64 x 64 each, stacked as 10 channels) -> [direction (3), log kappa]:
    one trunk per view, their 4x4 maps kept whole (where the finger lies is the answer), two linear layers."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96), cin: int = 5) -> None:
        super().__init__()
        self.cin = cin
        self.fine = view_trunk(cin, widths)
        self.context = view_trunk(cin, widths)
        self.head = nn.Sequential(nn.Linear(2 * 32 * 16, 128), nn.ReLU(inplace=True), nn.Linear(128, 4))
        with torch.no_grad():
            b = _bias(self.head[-1])
            b.zero_()
            b[3] = 2.0  # kappa e^2 ~ 7 at the start

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        f = torch.flatten(self.fine(x[:, : self.cin]), 1)
        c = torch.flatten(self.context(x[:, self.cin :]), 1)
        return self.head(torch.cat([f, c], dim=1))


def init_channels(folder: str, name: str) -> int:
    """Input channels of the model ``name`` in ``folder`` (its ``name``.pt, else its ``name``.onnx)."""
    from pathlib import Path

    pt, onnx_file = Path(folder) / f"{name}.pt", Path(folder) / f"{name}.onnx"
    if pt.exists():
        return int(torch.load(str(pt), weights_only=True)["features.0.0.weight"].shape[1])
    if onnx_file.exists():
        import onnxruntime as ort

        shape = ort.InferenceSession(str(onnx_file), providers=["CPUExecutionProvider"]).get_inputs()[0].shape
        return int(shape[1])
    raise FileNotFoundError(f"--init {folder}: neither {pt.name} nor {onnx_file.name} is there")
