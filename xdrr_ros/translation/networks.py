# Copyright 2026 xdrr_ros authors. Apache-2.0.
"""pix2pix networks (Isola et al. 2017; paper Fig. 5): a U-Net generator and a PatchGAN discriminator.

Generator: ``depth`` stride-2 4x4 convolutions down to 1x1 (128 px: depth 7), channels ngf, 2 ngf, 4 ngf,
then 8 ngf; LeakyReLU(0.2) before each down convolution, instance normalisation after (not on the first and
innermost); the decoder mirrors it with skip connections, ReLU, then a *resize-convolution* (bilinear x2 +
3x3 convolution, no checkerboard artefacts of transposed convolutions) and instance normalisation; dropout
0.5 in the first three decoder blocks (the innermost ones); Tanh output, one channel per vertebra (superior,
middle, inferior). Instance normalisation has no running statistics, so ``eval()`` computes exactly what
training computed, minus dropout: deterministic inference. Stochastic passes for the uncertainty re-enable
only the dropout layers (:func:`set_dropout`).

Discriminator: the 70x70 PatchGAN of pix2pix (n_layers = 3): 4x4 convolutions ndf, 2 ndf, 4 ndf (stride 2),
8 ndf (stride 1), 1 (stride 1), LeakyReLU(0.2), instance normalisation but on the first; it sees the X-ray
and the (real or generated) DRR channels concatenated and outputs one logit per patch.
"""
from __future__ import annotations

import sys

# torch imports triton lazily (its optimisers reach torch._dynamo); triton's bundled LLVM segfaults when
# Mesa's llvmpipe (the EGL context of the renderer's backend probe) already loaded another LLVM in this
# process. Nothing here compiles kernels, so triton is hidden unless something imported it before.
sys.modules.setdefault("triton", None)

import torch  # noqa: E402
from torch import nn  # noqa: E402


def _down(cin, cout, norm=True, act=True):
    layers = [nn.LeakyReLU(0.2)] if act else []
    layers.append(nn.Conv2d(cin, cout, 4, 2, 1, bias=not norm))
    if norm:
        layers.append(nn.InstanceNorm2d(cout, affine=True))
    return nn.Sequential(*layers)


def _up(cin, cout, norm=True, dropout=False):
    layers = [nn.ReLU(), nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False),
              nn.Conv2d(cin, cout, 3, 1, 1, bias=not norm)]
    if norm:
        layers.append(nn.InstanceNorm2d(cout, affine=True))
    if dropout:
        layers.append(nn.Dropout(0.5))
    return nn.Sequential(*layers)


class UNetGenerator(nn.Module):
    """X-ray patch (N, 1, S, S; with a shape prior (N, 4, S, S), :mod:`.prior`) -> DRR patch (N, 3, S, S) in
    [-1, 1], S = 2**depth."""

    def __init__(self, in_channels=1, out_channels=3, ngf=24, depth=7):
        super().__init__()
        chans = [ngf * min(2 ** i, 8) for i in range(depth)]
        self.downs = nn.ModuleList(
            [_down(in_channels, chans[0], norm=False, act=False)]
            + [_down(chans[i - 1], chans[i], norm=i < depth - 1) for i in range(1, depth)])
        ups = []
        for i in range(depth - 1, 0, -1):   # decoder block producing the resolution of encoder level i - 1
            cin = chans[i] if i == depth - 1 else 2 * chans[i]
            ups.append(_up(cin, chans[i - 1], dropout=(depth - 1 - i) < 3))
        self.ups = nn.ModuleList(ups)
        self.head = nn.Sequential(nn.ReLU(), nn.Upsample(scale_factor=2, mode="bilinear", align_corners=False),
                                  nn.Conv2d(2 * chans[0], out_channels, 3, 1, 1), nn.Tanh())
        self.config = {"in_channels": in_channels, "out_channels": out_channels, "ngf": ngf, "depth": depth}

    def forward(self, x):
        skips = []
        for down in self.downs:
            x = down(x)
            skips.append(x)
        x = skips.pop()
        for up in self.ups:
            x = torch.cat([up(x), skips.pop()], dim=1)
        return self.head(x)


class PatchDiscriminator(nn.Module):
    """(generator input (N, C, S, S), DRR (N, 3, S, S)) -> patch logits (N, 1, S/8 - 2, S/8 - 2);
    ``in_channels`` = C + 3."""

    def __init__(self, in_channels=4, ndf=32, n_layers=3):
        super().__init__()
        layers = [nn.Conv2d(in_channels, ndf, 4, 2, 1), nn.LeakyReLU(0.2)]
        c = ndf
        for i in range(1, n_layers + 1):
            cout = ndf * min(2 ** i, 8)
            layers += [nn.Conv2d(c, cout, 4, 2 if i < n_layers else 1, 1, bias=False),
                       nn.InstanceNorm2d(cout, affine=True), nn.LeakyReLU(0.2)]
            c = cout
        layers.append(nn.Conv2d(c, 1, 4, 1, 1))
        self.net = nn.Sequential(*layers)

    def forward(self, xray, drr):
        return self.net(torch.cat([xray, drr], dim=1))


def init_weights(module, gain=0.02):
    """pix2pix initialisation: N(0, 0.02) convolutions, N(1, 0.02) norm scales, zero biases."""
    for m in module.modules():
        if isinstance(m, nn.Conv2d):
            nn.init.normal_(m.weight, 0.0, gain)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.InstanceNorm2d) and m.affine:
            nn.init.normal_(m.weight, 1.0, gain)
            nn.init.zeros_(m.bias)


def set_dropout(module, active):
    """Switch only the dropout layers to training mode (Monte-Carlo passes) or back to eval."""
    for m in module.modules():
        if isinstance(m, nn.Dropout):
            m.train(active)


def parameter_count(module):
    """Number of trainable parameters."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
