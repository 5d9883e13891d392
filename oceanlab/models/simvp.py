"""SimVP-style member family: a strided conv encoder, a translator of gated large-kernel
blocks (after SimVPv2's gSTA and TAU) and a decoder writing all L leads, vectorised over
members (``oceanlab.models.direct``).

Per member: encoder conv 3x3 at full resolution (``hidden // 2`` channels) -> conv 3x3
stride 2 (half resolution, ``hidden`` channels); ``blocks`` translator blocks, each
``x + W(f * sigmoid(g))`` with ``(f, g)`` a 1x1 conv of a depthwise 5x5 then a depthwise 7x7
dilated 3 (a 23-cell reach) of the normalised input, then ``x + MLP(norm(x))`` (1x1 convs,
ratio 2); decoder 1x1 conv and a pixel shuffle back to full resolution, joined with the
encoder's full-resolution features by a conv 3x3. GELU activations, per-member group norms.
The full-resolution layers are kept narrow: they cost four times the half-resolution ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F

from oceanlab.models.direct import (
    DirectConfig,
    DirectNet,
    cat_members,
    grouped_conv,
    member_norm,
    split_channels,
)


@dataclass(frozen=True)
class SimVPConfig(DirectConfig):
    """A ``DirectConfig`` for ``SimVPNet``: ``hidden`` channels at half resolution (``hidden
    // 2`` at full), ``blocks`` translator blocks."""


class GatedBlock(nn.Module):
    """One translator block for ``members`` members of ``channels`` channels each."""

    def __init__(self, members: int, channels: int):
        super().__init__()
        self.members = members
        self.norm_mix = member_norm(members, channels)
        self.local = grouped_conv(members, channels, channels, 5, depthwise=True)
        self.wide = grouped_conv(members, channels, channels, 7, dilation=3, depthwise=True)
        self.gates = grouped_conv(members, channels, 2 * channels, 1)
        self.mix = grouped_conv(members, channels, channels, 1)
        self.norm_mlp = member_norm(members, channels)
        self.expand = grouped_conv(members, channels, 2 * channels, 1)
        self.reduce = grouped_conv(members, 2 * channels, channels, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, B * C, Y, X) -> the same shape."""
        f, g = split_channels(self.gates(self.wide(self.local(self.norm_mix(x)))),
                             self.members, 2)
        x = x + self.mix(f * torch.sigmoid(g))
        return x + self.reduce(F.gelu(self.expand(self.norm_mlp(x))))


class SimVPNet(DirectNet):
    """Encoder, translator and decoder at ``config.hidden`` channels per member at half
    resolution, ``hidden // 2`` at full."""

    stride = 2

    def __init__(self, config: SimVPConfig):
        b, h = config.members, config.hidden
        top = max(1, h // 2)
        super().__init__(config, top)
        self.enc_full = grouped_conv(b, config.in_channels, top)
        self.norm_full = member_norm(b, top)
        self.enc_half = grouped_conv(b, top, h, stride=2)
        self.norm_half = member_norm(b, h)
        self.translator = nn.Sequential(*(GatedBlock(b, h) for _ in range(config.blocks)))
        self.up = grouped_conv(b, h, 4 * top, 1)
        self.norm_up = member_norm(b, top)
        self.merge = grouped_conv(b, 2 * top, top)
        self.norm_merge = member_norm(b, top)

    def body(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, B * Cin, Y, X), Y and X even -> (N, B * (hidden // 2), Y, X)."""
        b = self.config.members
        full = F.gelu(self.norm_full(self.enc_full(x)))
        half = self.translator(F.gelu(self.norm_half(self.enc_half(full))))
        up = F.gelu(self.norm_up(F.pixel_shuffle(self.up(half), 2)))  # member-major stays
        return F.gelu(self.norm_merge(self.merge(cat_members([up, full], b))))
