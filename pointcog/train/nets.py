"""The torch definitions of the shipped nets (training only; run time uses their ONNX exports)."""

from __future__ import annotations

import torch
from torch import nn


def conv_bn(cin: int, cout: int, stride: int = 1, k: int = 3) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, k, stride, k // 2, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def dws(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    """Depthwise-separable 3x3 conv: depthwise + BN + ReLU, pointwise + BN + ReLU."""
    return nn.Sequential(nn.Conv2d(cin, cin, 3, stride, 1, groups=cin, bias=False), nn.BatchNorm2d(cin), nn.ReLU(inplace=True),
                         nn.Conv2d(cin, cout, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


class CenterNet(nn.Module):
    """Encoder to stride 16 (or 32), top-down path back to stride 4, head: [sigmoid heat, off_x, off_y, log_w, log_h]."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96), deep: bool = False, size_prior: float = 30.0) -> None:
        super().__init__()
        w1, w2, w3, w4 = widths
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
        self.head = nn.Sequential(nn.Conv2d(w2, w2, 3, 1, 1), nn.ReLU(inplace=True), nn.Conv2d(w2, 5, 1))
        with torch.no_grad():
            b = self.head[-1].bias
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


def crop_trunk(widths: tuple[int, ...]) -> nn.Sequential:
    """The small-crop encoder of GestureNet and RefineNet: conv stem, four depthwise-separable stages, stride 16."""
    w1, w2, w3, w4 = widths
    return nn.Sequential(conv_bn(3, w1, 2), dws(w1, w2, 2), dws(w2, w2), dws(w2, w3, 2), dws(w3, w3), dws(w3, w4, 2),
                         dws(w4, w4))


class GestureNet(nn.Module):
    """Hand crop (3x64x64) -> P(pointing): conv stem, four depthwise-separable stages with BN, global pooling."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96)) -> None:
        super().__init__()
        self.features = crop_trunk(widths)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.drop = nn.Dropout(0.2)
        self.fc = nn.Linear(widths[-1], 1)

    def logits(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.drop(torch.flatten(self.pool(self.features(x)), 1)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.logits(x))


class RefineNet(nn.Module):
    """Candidate crop (3x64x64) -> [logit P(hand), four edge corrections]: the GestureNet trunk to stride 16,
    then the whole 4x4 map (not pooled: where the hand's edges lie is the answer) through two linear layers."""

    def __init__(self, widths: tuple[int, ...] = (16, 32, 64, 96), side: int = 64) -> None:
        super().__init__()
        self.features = crop_trunk(widths)
        self.fc = nn.Sequential(nn.Linear(widths[-1] * (side // 16) ** 2, 64), nn.ReLU(inplace=True), nn.Linear(64, 5))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(torch.flatten(self.features(x), 1))


def export_onnx(model: nn.Module, example: torch.Tensor, path: str, dynamic_batch: bool = True) -> None:
    """Export with the TorchScript exporter (one self-contained .onnx file, no external .onnx.data)."""
    model.eval()
    axes = {"input": {0: "batch"}, "output": {0: "batch"}} if dynamic_batch else None
    torch.onnx.export(model, example, path, input_names=["input"], output_names=["output"], opset_version=17,
                      dynamic_axes=axes, dynamo=False)
