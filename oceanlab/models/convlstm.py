"""ConvLSTM of the paper's eqs. 8-12 with a causal 3D-conv head, vectorised over members.

One ``ConvLSTMNet`` holds ``members`` independent networks side by side: every convolution is
grouped (``groups=members``), so member ``b`` only ever sees its own channels. A single network
is ``members=1``. Peephole weights ``Wci, Wcf, Wco`` are parameters of shape
``(members, filters, 1, 1)``: one weight per channel, broadcast over space, so the net runs on
any grid size.

Shapes: inputs ``(batch, time, member, channel, y, x)``; predictions ``(batch, time, member, y,
x)``; prediction ``t`` is the forecast of frame ``t + 1`` and depends on inputs ``0..t`` only.
Values are normalised units (the ``Normaliser``'s [0, 1]); land is filled with 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

CLOCK_CHANNELS = 4
MAX_DISPLACEMENT = 3.0  # cells per frame an advecting head can move water (tanh-bounded)


@dataclass(frozen=True)
class ConvLSTMConfig:
    """Architecture. ``delta``: the head predicts the change from the input's first channel;
    ``clock``: 4 more input channels, sin/cos of the input frame's hour of day and day of year
    (constant over space), so the net knows the phase of the diurnal and seasonal cycles.
    ``sst_gain``, ``sst_offset``: the SST channel enters the cells as ``(sst - offset) * gain``
    over water and a delta head's output is divided by ``gain`` (normalised SST varies by a few
    hundredths between frames; a gain brings that to order 0.1-1).
    ``advect``: the head predicts per cell a displacement (dy, dx, cells per frame, at most
    ``MAX_DISPLACEMENT``) and a source term; the next frame is the input frame sampled
    bilinearly at the departure point ``(y - dy, x - dx)`` over water only
    (``semi_lagrangian``) plus the source (divided by ``gain``), as optical-flow nowcasting
    extrapolates. It replaces the delta head (``delta`` is then ignored).
    ``lead_channel``: 0, or the number of leads L: one more input channel holding, at every
    step, the lead its output forecasts over L (1 / L after a true frame, (k + 1) / L after
    the k-th fed forecast; ``with_lead``), so a residual net rolled out on forecasts knows how
    far out it is.
    ``dilations``: one dilation per layer of the gate convolutions (empty: all 1); a dilated
    layer sees further at the same cost, e.g. (1, 2, 4) widens a step's receptive field from 3
    to 7 cells in each direction for 3 x 3 kernels."""

    clock: bool = False
    filters: tuple[int, ...] = (16, 16, 16)
    kernel: int = 3
    head_time: int = 2  # the head sees the last ``head_time`` top-layer hidden states
    delta: bool = True
    members: int = 1
    sst_gain: float = 1.0
    sst_offset: float = 0.0
    advect: bool = False
    lead_channel: int = 0
    dilations: tuple[int, ...] = ()

    def __post_init__(self):
        if self.dilations and (len(self.dilations) != len(self.filters)
                               or min(self.dilations) < 1):
            raise ValueError(f"dilations must be one integer >= 1 per layer "
                             f"({len(self.filters)}), got {self.dilations}")

    def layer_dilations(self) -> tuple[int, ...]:
        """The dilation of each layer's gate convolution."""
        return tuple(self.dilations) or (1,) * len(self.filters)

    @property
    def in_channels(self) -> int:  # SST (land 0), water mask, clock, lead
        return 2 + (CLOCK_CHANNELS if self.clock else 0) + (1 if self.lead_channel else 0)

    @property
    def head_outputs(self) -> int:
        """Head channels per member: dy, dx, source for an advecting head, else one."""
        return 3 if self.advect else 1

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> ConvLSTMConfig:
        d = dict(d)
        d["filters"] = tuple(int(f) for f in d["filters"])
        d["dilations"] = tuple(int(v) for v in d.get("dilations", ()))
        return cls(**d)


class ConvLSTMCell(nn.Module):
    """One ConvLSTM layer (eqs. 8-12) for ``members`` networks at once.

    Works channels-last: ``x`` (N, Y, X, B, Cin), ``h`` and ``c`` (N, Y, X, B, F), so the
    grouped convolution runs on oneDNN's fast NHWC path and the gate arithmetic on contiguous
    memory.
    """

    def __init__(self, in_channels: int, filters: int, kernel: int, members: int,
                 dilation: int = 1):
        super().__init__()
        self.filters, self.members = filters, members
        self.gates = nn.Conv2d(members * (in_channels + filters), members * 4 * filters,
                               kernel, padding=dilation * (kernel // 2), dilation=dilation,
                               groups=members)
        self.w_ci = nn.Parameter(torch.zeros(members, filters, 1, 1))
        self.w_cf = nn.Parameter(torch.zeros(members, filters, 1, 1))
        self.w_co = nn.Parameter(torch.zeros(members, filters, 1, 1))
        with torch.no_grad():  # forget-gate bias 1: remember by default
            self.gates.bias.view(members, 4, filters)[:, 1] = 1.0

    def forward(self, x: torch.Tensor, h: torch.Tensor, c: torch.Tensor):
        """x: (N, Y, X, B, Cin); h, c: (N, Y, X, B, F) -> new (h, c)."""
        n, ny, nx, b, _ = x.shape
        z = channels_last_conv(self.gates, torch.cat([x, h], dim=-1).view(n, ny, nx, -1))
        # gate-major copy: each gate's (N, Y, X, B, F) is contiguous for the elementwise math
        # (stacking the 4 gate views is a cheaper copy than a 6-d permute, with the same values)
        gates = torch.stack(z.reshape(n, ny, nx, b, 4, self.filters).unbind(4))
        zi, zf, zc, zo = gates.unbind(0)
        w_ci, w_cf, w_co = (w.view(b, self.filters) for w in (self.w_ci, self.w_cf, self.w_co))
        i = torch.sigmoid(torch.addcmul(zi, w_ci, c))
        f = torch.sigmoid(torch.addcmul(zf, w_cf, c))
        c = torch.addcmul(i * torch.tanh(zc), f, c)
        o = torch.sigmoid(torch.addcmul(zo, w_co, c))
        return o * torch.tanh(c), c


def channels_last_conv(conv: nn.Conv2d, x: torch.Tensor) -> torch.Tensor:
    """``conv`` on x (N, Y, X, C) -> (N, Y, X, C_out), in NHWC memory throughout."""
    out = conv(x.permute(0, 3, 1, 2))  # an NCHW view of NHWC memory: oneDNN keeps NHWC
    return out.permute(0, 2, 3, 1)


@dataclass
class State:
    """Recurrent state: per layer (h, c) ``(N, Y, X, B, F)`` and the head's past hidden states
    ``(N, head_time - 1, Y, X, B, F)``."""

    h: list[torch.Tensor]
    c: list[torch.Tensor]
    past: torch.Tensor

    def select(self, index) -> State:
        """The state of some batch entries (``index`` into the batch axis)."""
        return State([t[index] for t in self.h], [t[index] for t in self.c], self.past[index])

    @staticmethod
    def stack(states: list[State]) -> State:
        """Concatenate states along the batch axis."""
        layers = range(len(states[0].h))
        return State([torch.cat([s.h[k] for s in states]) for k in layers],
                     [torch.cat([s.c[k] for s in states]) for k in layers],
                     torch.cat([s.past for s in states]))


class ConvLSTMNet(nn.Module):
    """Stacked ConvLSTM layers plus a single-filter 3D-conv head, causal in time."""

    def __init__(self, config: ConvLSTMConfig):
        super().__init__()
        self.config = config
        b, chans = config.members, (config.in_channels, *config.filters)
        self.cells = nn.ModuleList(
            ConvLSTMCell(chans[k], chans[k + 1], config.kernel, b, dilation)
            for k, dilation in enumerate(config.layer_dilations())
        )
        self.head = nn.Conv3d(b * config.filters[-1], b * config.head_outputs,
                              (config.head_time, config.kernel, config.kernel),
                              padding=(0, config.kernel // 2, config.kernel // 2), groups=b)
        if config.delta or config.advect:  # start from persistence: no change, no motion
            with torch.no_grad():
                self.head.weight.mul_(0.1)
                self.head.bias.zero_()

    def apply_head(self, seq: torch.Tensor) -> torch.Tensor:
        """The causal 3D conv over hidden states seq (N, T + kt - 1, Y, X, B, F) ->
        (N, T, B, Y, X), or (N, T, B, 3, Y, X) for an advecting head.

        Computed as a 2D conv over the ``kt`` stacked time taps (the same arithmetic as
        ``Conv3d`` without time padding; much faster on CPU for grouped kernels).
        """
        kt = self.config.head_time
        n, t_all, ny, nx, b, f = seq.shape
        t = t_all - kt + 1
        taps = seq.unfold(1, kt, 1).reshape(n * t, ny, nx, b * f * kt)  # channel (b, f, tap)
        k = self.config.head_outputs
        weight = self.head.weight.reshape(b * k, f * kt, *self.head.weight.shape[3:])
        out = F.conv2d(taps.permute(0, 3, 1, 2), weight, self.head.bias,
                       padding=self.config.kernel // 2, groups=b)
        return out.reshape(n, t, b, ny, nx) if k == 1 else out.reshape(n, t, b, k, ny, nx)

    def scale_sst(self, x: torch.Tensor) -> torch.Tensor:
        """x (N, T, B, Cin, Y, X) with channel 0 as ``(sst - offset) * gain`` over water."""
        gain, offset = self.config.sst_gain, self.config.sst_offset
        if gain == 1.0 and offset == 0.0:
            return x
        sst = (x[:, :, :, :1] - offset * x[:, :, :, 1:2]) * gain
        return torch.cat([sst, x[:, :, :, 1:]], dim=3)

    def init_state(self, n: int, ny: int, nx: int, device=None) -> State:
        b, fs = self.config.members, self.config.filters
        zeros = [torch.zeros(n, ny, nx, b, f, device=device) for f in fs]
        past = torch.zeros(n, self.config.head_time - 1, ny, nx, b, fs[-1], device=device)
        return State(list(zeros), [z.clone() for z in zeros], past)

    def forward(self, x: torch.Tensor, state: State | None = None) -> tuple[torch.Tensor, State]:
        """x: (N, T, B, Cin, Y, X) -> (predictions (N, T, B, Y, X), state after the last step)."""
        n, t, b, _, ny, nx = x.shape
        if state is None:
            state = self.init_state(n, ny, nx, x.device)
        h, c = list(state.h), list(state.c)
        x_last = self.scale_sst(x).permute(0, 1, 4, 5, 2, 3).contiguous()  # (N, T, Y, X, B, Cin)
        tops = []
        for step in range(t):
            inp = x_last[:, step]
            for k, cell in enumerate(self.cells):
                h[k], c[k] = cell(inp, h[k], c[k])
                inp = h[k]
            tops.append(inp)
        seq = torch.cat([state.past, torch.stack(tops, dim=1)], dim=1)  # (N, T+kt-1, Y, X, B, F)
        out = self.apply_head(seq)  # (N, T, B, Y, X); advecting: (N, T, B, 3, Y, X)
        if self.config.advect:
            out = self.advect(out, x)
        elif self.config.delta:
            out = out / self.config.sst_gain + x[:, :, :, 0]
        past = seq[:, seq.shape[1] - (self.config.head_time - 1):]
        return out, State(h, c, past)

    def advect(self, head: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """The next frames (N, T, B, Y, X) from an advecting head's output head (N, T, B, 3, Y,
        X) (raw dy, dx, source) and the inputs x (N, T, B, Cin, Y, X): frame (channel 0)
        moved by the displacement over water (channel 1), plus the source."""
        displacement = MAX_DISPLACEMENT * torch.tanh(head[:, :, :, :2])
        moved = semi_lagrangian(x[:, :, :, 0], x[:, :, :, 1], displacement)
        return moved + head[:, :, :, 2] / self.config.sst_gain


def semi_lagrangian(field: torch.Tensor, water: torch.Tensor,
                    displacement: torch.Tensor) -> torch.Tensor:
    """``field`` at the departure points ``(y - dy, x - dx)``, bilinear over water only: the
    four neighbours' weights on land are dropped and the rest renormalised; where all four are
    land the cell keeps its own value. Differentiable in ``field`` and ``displacement``.

    field, water: (..., Y, X) (water float 0/1); displacement: (..., 2, Y, X) in cells
    (dy along +y, dx along +x). Edges are clamped (``padding_mode='border'``).
    """
    *lead, ny, nx = field.shape
    flat = field.reshape(-1, ny, nx)
    wet = water.expand_as(field).reshape(-1, ny, nx)
    dy, dx = displacement.reshape(-1, 2, ny, nx).unbind(1)
    yy = torch.arange(ny, dtype=field.dtype, device=field.device)[:, None]
    xx = torch.arange(nx, dtype=field.dtype, device=field.device)[None, :]
    # grid_sample's coordinates: -1 and 1 at the centres of the first and last cells
    gx = (xx - dx) * (2.0 / max(nx - 1, 1)) - 1.0
    gy = (yy - dy) * (2.0 / max(ny - 1, 1)) - 1.0
    both = F.grid_sample(torch.stack([flat * wet, wet], 1), torch.stack([gx, gy], -1),
                         mode="bilinear", padding_mode="border", align_corners=True)
    weight = both[:, 1]
    moved = torch.where(weight > 1e-3, both[:, 0] / weight.clamp_min(1e-3), flat)
    return moved.reshape(*lead, ny, nx)


def masked_mse(pred: torch.Tensor, target: torch.Tensor, water: torch.Tensor) -> torch.Tensor:
    """Mean squared error over water cells; ``water`` (float 0/1) broadcasts against ``pred``."""
    water = water.expand_as(pred)
    return ((pred - target) ** 2 * water).sum() / water.sum().clamp_min(1.0)


def land_to_zero(frames: torch.Tensor, water: torch.Tensor) -> torch.Tensor:
    """Fill land with 0 (normalised units), as the nets' inputs expect."""
    return torch.where(water > 0, frames, torch.zeros((), dtype=frames.dtype))



def stack_inputs(frames: torch.Tensor, water: torch.Tensor,
                 clock: torch.Tensor | None = None) -> torch.Tensor:
    """Net inputs (N, T, B, C, Y, X) = [frame with land 0, water mask, clock channels].

    frames: (N, T, B, Y, X) normalised; water: (N, B, Y, X) float 0/1; clock: None or
    (N, T, B, 4) from ``clock_features``.
    """
    water_seq = water[:, None].expand_as(frames)
    channels = [frames * water_seq, water_seq]
    if clock is not None:
        channels += [clock[..., k, None, None].expand_as(frames) for k in range(clock.shape[-1])]
    return torch.stack(channels, dim=3)


def with_lead(x: torch.Tensor, net: ConvLSTMNet, lead) -> torch.Tensor:
    """Inputs x (N, T, B, C, Y, X) with the lead channel of ``net`` appended (x itself when
    it has none): ``lead`` (a number, or (N, T) per step) over the net's ``lead_channel``."""
    leads = net.config.lead_channel
    if not leads:
        return x
    n, t, b, _, ny, nx = x.shape
    value = torch.as_tensor(lead, dtype=x.dtype, device=x.device) / leads
    channel = value.reshape(-1, t if value.ndim else 1, 1, 1, 1, 1).expand(n, t, b, 1, ny, nx)
    return torch.cat([x, channel], dim=3)


def clock_features(times: np.ndarray) -> np.ndarray:
    """(time, 4) float32: sin/cos of the hour of day and of the day of the year."""
    times = np.asarray(times, dtype="datetime64[s]")
    hours = (times - times.astype("datetime64[D]")).astype(np.float64) / 3600.0
    days = (times - times.astype("datetime64[Y]")).astype(np.float64) / 86400.0
    day_phase, year_phase = 2 * np.pi * hours / 24.0, 2 * np.pi * days / 365.25
    return np.stack([np.sin(day_phase), np.cos(day_phase), np.sin(year_phase),
                     np.cos(year_phase)], -1).astype(np.float32)


def float32_arrays(net: ConvLSTMNet) -> dict[str, np.ndarray]:
    """The net's weights as float32 CPU arrays (whatever device and dtype it is on)."""
    return {k: v.detach().to("cpu", torch.float32).numpy() for k, v in net.state_dict().items()}
