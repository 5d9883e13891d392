"""Recurrent-free member families: nets that read the last K frames at once and write all L
leads in one pass (direct multi-lead), vectorised over members.

A ``DirectNet`` holds ``members`` independent networks side by side, like ``ConvLSTMNet``:
every convolution is grouped (``groups=members``, or one group per channel for depthwise
ones) and every normalisation is per member, so member ``b`` only ever sees its own channels
and every parameter's first axis is member-major. Subclasses (``simvp``, ``unet``) build the
body; this module holds what they share: the input channels, padding any grid to the body's
stride, and the heads.

Shapes: ``frames`` (N, K, B, Y, X), the K true frames up to and including each init,
normalised, land 0; ``water`` (N, B, Y, X) float 0/1; ``clock`` (N, B, 4) of the init frame
or None; ``feed`` (N, L, B, Y, X) (a net with ``fed``: the ensemble-mean forecasts the
residual net reads) or None. Output (N, L, B, Y, X): lead ``k``'s forecast at ``[:, k - 1]``
(``ln s^2`` for a net without ``delta`` or ``advect``). The forecast sees ``frames`` only, so
it is causal by construction.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional as F

from oceanlab.models.convlstm import CLOCK_CHANNELS, MAX_DISPLACEMENT, semi_lagrangian


@dataclass(frozen=True)
class DirectConfig:
    """Architecture of a direct multi-lead family. ``context``: K true frames in (as input
    channels); ``leads``: L leads out; ``hidden``: channels per member of the body (its
    family says where); ``blocks``: the body's translator (or bottleneck) blocks.
    ``clock``: 4 more input channels, sin/cos of the init frame's hour of day and day of
    year (the leads' phases follow from it at a fixed frame spacing). ``delta``: lead ``k``
    is the last frame plus the head's ``k``-th output (divided by ``sst_gain``); ``advect``:
    lead ``k`` is the last frame moved semi-Lagrangian by the head's ``k``-th displacement
    (at most ``k * MAX_DISPLACEMENT`` cells) plus its source; neither: the raw outputs
    (the residual net's ``ln s^2``). ``fed``: the net also reads L forecast frames
    (``feed``) as input channels. ``sst_gain``, ``sst_offset``: SST channels enter as
    ``(sst - offset) * gain`` over water, as in ``ConvLSTMConfig``."""

    clock: bool = False
    delta: bool = True
    advect: bool = False
    members: int = 1
    sst_gain: float = 1.0
    sst_offset: float = 0.0
    context: int = 8
    leads: int = 10
    hidden: int = 32
    blocks: int = 4
    fed: bool = False

    def __post_init__(self):
        if self.context < 1 or self.leads < 1 or self.hidden < 2 or self.blocks < 0:
            raise ValueError(f"a direct net needs context >= 1, leads >= 1, hidden >= 2 and "
                             f"blocks >= 0, got {self.context}, {self.leads}, {self.hidden}, "
                             f"{self.blocks}")

    @property
    def in_channels(self) -> int:
        """Input channels per member: K frames, the water mask, the clock, L fed frames."""
        return (self.context + 1 + (CLOCK_CHANNELS if self.clock else 0)
                + (self.leads if self.fed else 0))

    @property
    def head_outputs(self) -> int:
        """Head channels per member and lead: dy, dx, source for an advecting head, else one."""
        return 3 if self.advect else 1

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict):
        return cls(**d)


class PhaseDilatedConv2d(nn.Conv2d):
    """A 'same'-padded, stride-1 dilated depthwise conv computed as an undilated one on each of
    the dilation^2 phase sub-grids (cells ``(i, j)`` with the same ``(i mod d, j mod d)``):
    the same numbers and parameters as ``nn.Conv2d``, but PyTorch's CPU dilated depthwise
    kernel is slow: 89 against 36 ms for the 7x7 dilated 3 of 20 SimVP members on 8 inits of
    25x25 half-resolution cells (2 cores; no gain for the 12x12 of training crops)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        d, n, c, ny, nx = self.dilation[0], *x.shape
        pad_y, pad_x = -ny % d, -nx % d  # zeros past the edge, as the 'same' padding's
        sy, sx = (ny + pad_y) // d, (nx + pad_x) // d
        phases = (F.pad(x, (0, pad_x, 0, pad_y)).view(n, c, sy, d, sx, d)
                  .permute(0, 3, 5, 1, 2, 4).reshape(n * d * d, c, sy, sx))
        out = F.conv2d(phases, self.weight, self.bias, padding=self.kernel_size[0] // 2,
                       groups=self.groups)
        out = out.view(n, d, d, c, sy, sx).permute(0, 3, 4, 1, 5, 2)
        return out.reshape(n, c, sy * d, sx * d)[:, :, :ny, :nx]


def grouped_conv(members: int, cin: int, cout: int, kernel: int = 3, stride: int = 1,
                 dilation: int = 1, depthwise: bool = False) -> nn.Conv2d:
    """A 'same'-padded conv of ``cin`` -> ``cout`` channels per member for ``members`` members
    (depthwise: one group per channel, ``cout == cin``; dilated, as ``PhaseDilatedConv2d``)."""
    groups = members * cin if depthwise else members
    kind = PhaseDilatedConv2d if depthwise and dilation > 1 and stride == 1 else nn.Conv2d
    return kind(members * cin, members * cout, kernel, stride=stride,
                padding=dilation * (kernel // 2), dilation=dilation, groups=groups)


def member_norm(members: int, channels: int) -> nn.GroupNorm:
    """Per-member normalisation over each member's channels and cells (a layer norm)."""
    return nn.GroupNorm(members, members * channels)


def cat_members(tensors: list[torch.Tensor], members: int) -> torch.Tensor:
    """Concatenate member-major channel blocks (N, B * C_i, Y, X) member by member ->
    (N, B * sum C_i, Y, X), so member ``b``'s channels stay contiguous."""
    n, _, ny, nx = tensors[0].shape
    parts = [t.reshape(n, members, -1, ny, nx) for t in tensors]
    return torch.cat(parts, 2).reshape(n, -1, ny, nx)


def split_channels(x: torch.Tensor, members: int, parts: int) -> tuple[torch.Tensor, ...]:
    """Split each member's channels of x (N, B * C, Y, X) into ``parts`` equal chunks, each
    (N, B * C / parts, Y, X) member-major."""
    n, _, ny, nx = x.shape
    chunks = x.reshape(n, members, parts, -1, ny, nx).unbind(2)
    return tuple(c.reshape(n, -1, ny, nx) for c in chunks)


class DirectNet(nn.Module):
    """Base of the direct multi-lead families: inputs, padding and heads around ``body``.

    Subclasses set ``stride`` (the grid must be a multiple of it; inputs are zero-padded,
    land-like, and outputs cropped back) and implement ``body(x (N, B * Cin, Y, X)) ->
    (N, B * width, Y, X)``; ``width`` is the channels per member the 1x1 head reads.
    """

    stride = 1

    def __init__(self, config: DirectConfig, width: int):
        super().__init__()
        self.config = config
        b, outputs = config.members, config.leads * config.head_outputs
        self.head = nn.Conv2d(b * width, b * outputs, 1, groups=b)
        if config.delta or config.advect:  # start at persistence: no change, no motion
            with torch.no_grad():  # (the head's weights still learn: its inputs are not 0)
                self.head.weight.zero_()
                self.head.bias.zero_()

    def body(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def inputs(self, frames: torch.Tensor, water: torch.Tensor, clock: torch.Tensor | None,
               feed: torch.Tensor | None) -> torch.Tensor:
        """Input channels (N, B * Cin, Y, X), member-major: the K frames and the fed frames as
        ``(sst - offset) * gain`` over water, the water mask, the clock."""
        cfg = self.config
        n, _, b, ny, nx = frames.shape
        wet = water[:, None]  # (N, 1, B, Y, X)

        def scaled(sst: torch.Tensor) -> torch.Tensor:  # (N, T, B, Y, X) -> (N, B, T, Y, X)
            return ((sst - cfg.sst_offset) * wet * cfg.sst_gain).transpose(1, 2)

        channels = [scaled(frames), water[:, :, None]]
        if cfg.clock:
            channels.append(clock[..., None, None].expand(n, b, CLOCK_CHANNELS, ny, nx))
        if feed is not None:
            channels.append(scaled(feed))
        return torch.cat(channels, 2).reshape(n, b * cfg.in_channels, ny, nx)

    def forward(self, frames: torch.Tensor, water: torch.Tensor,
                clock: torch.Tensor | None = None,
                feed: torch.Tensor | None = None) -> torch.Tensor:
        """frames (N, K, B, Y, X), water (N, B, Y, X), clock (N, B, 4) or None, feed
        (N, L, B, Y, X) or None -> lead forecasts (N, L, B, Y, X)."""
        cfg = self.config
        n, k, b, ny, nx = frames.shape
        if k != cfg.context or b != cfg.members:
            raise ValueError(f"expected frames (N, {cfg.context}, {cfg.members}, Y, X), got "
                             f"{tuple(frames.shape)}")
        if (feed is not None) != cfg.fed or (clock is not None) != cfg.clock:
            raise ValueError(f"this net takes feed: {cfg.fed}, clock: {cfg.clock}")
        x = self.inputs(frames, water, clock, feed)
        pad_y, pad_x = -ny % self.stride, -nx % self.stride
        out = self.head(self.body(F.pad(x, (0, pad_x, 0, pad_y))))[..., :ny, :nx]
        out = out.reshape(n, b, cfg.leads, cfg.head_outputs, ny, nx).transpose(1, 2)
        last = frames[:, -1:]  # (N, 1, B, Y, X)
        if cfg.advect:
            lead = torch.arange(1, cfg.leads + 1, dtype=out.dtype, device=out.device)
            reach = MAX_DISPLACEMENT * lead.reshape(1, -1, 1, 1, 1, 1)
            moved = semi_lagrangian(last.expand(-1, cfg.leads, -1, -1, -1), water[:, None],
                                    reach * torch.tanh(out[:, :, :, :2]))
            return moved + out[:, :, :, 2] / cfg.sst_gain
        if cfg.delta:
            return last + out[:, :, :, 0] / cfg.sst_gain
        return out[:, :, :, 0]
