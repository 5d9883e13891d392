"""Small U-Net member family: two stride-2 levels with skips, writing all L leads at full
resolution, vectorised over members (``oceanlab.models.direct``).

Per member: full resolution at ``hidden // 2`` channels (two convs 3x3), half resolution at
``hidden`` (a stride-2 conv and a conv), quarter resolution at ``hidden`` (a stride-2 conv and
``blocks`` residual blocks ``x + conv(gelu(norm(x)))``); back up by nearest upsampling, each
level joined with its skip by a conv 3x3. GELU activations.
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
)


@dataclass(frozen=True)
class UNetConfig(DirectConfig):
    """A ``DirectConfig`` for ``UNet``: ``hidden // 2`` channels at full resolution, ``hidden``
    below, ``blocks`` residual blocks at quarter resolution."""


class ResidualBlock(nn.Module):
    """``x + conv3x3(gelu(norm(x)))`` for ``members`` members of ``channels`` channels."""

    def __init__(self, members: int, channels: int):
        super().__init__()
        self.norm = member_norm(members, channels)
        self.conv = grouped_conv(members, channels, channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv(F.gelu(self.norm(x)))


class UNet(DirectNet):
    """Two-level U-Net at ``config.hidden // 2`` and ``config.hidden`` channels per member."""

    stride = 4

    def __init__(self, config: UNetConfig):
        b, h = config.members, config.hidden
        top = max(1, h // 2)
        super().__init__(config, top)
        self.enc_full_in = grouped_conv(b, config.in_channels, top)
        self.enc_full = grouped_conv(b, top, top)
        self.enc_half_in = grouped_conv(b, top, h, stride=2)
        self.enc_half = grouped_conv(b, h, h)
        self.enc_quarter = grouped_conv(b, h, h, stride=2)
        self.bottleneck = nn.Sequential(*(ResidualBlock(b, h) for _ in range(config.blocks)))
        self.dec_half = grouped_conv(b, 2 * h, h)
        self.dec_full = grouped_conv(b, h + top, top)

    def body(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, B * Cin, Y, X), Y and X multiples of 4 -> (N, B * (hidden // 2), Y, X)."""
        b = self.config.members
        full = F.gelu(self.enc_full(F.gelu(self.enc_full_in(x))))
        half = F.gelu(self.enc_half(F.gelu(self.enc_half_in(full))))
        quarter = self.bottleneck(F.gelu(self.enc_quarter(half)))
        half = F.gelu(self.dec_half(cat_members([upsample(quarter), half], b)))
        return F.gelu(self.dec_full(cat_members([upsample(half), full], b)))


def upsample(x: torch.Tensor) -> torch.Tensor:
    """Nearest-neighbour upsampling by 2 (channel by channel, so member-major stays)."""
    return F.interpolate(x, scale_factor=2, mode="nearest")
