"""The forecast of a direct multi-lead ensemble (``oceanlab.models.direct``): members and
residual net read the K frames up to each init and write L leads at once; past L the block is
rolled out, each member reading its own forecasts and the residual net the ensemble mean."""

from __future__ import annotations

import torch

from oceanlab.models.direct import DirectNet


class DirectForecast:
    """``forecast_normalised`` of B direct members and a direct residual net (``fed``: it
    reads the ensemble-mean forecasts as input channels)."""

    def __init__(self, members: DirectNet, residual: DirectNet):
        if type(members) is not type(residual):
            raise ValueError(f"the members and the residual net must be of one family, got "
                             f"{type(members).__name__} and {type(residual).__name__}")
        m, r = members.config, residual.config
        if not r.fed or r.members != 1 or (m.context, m.leads, m.clock) != (
                r.context, r.leads, r.clock):
            raise ValueError("the residual net must be one fed member with the members' "
                             "context, leads and clock")
        self.members, self.residual = members, residual

    def forecast_normalised(self, frames: torch.Tensor, water: torch.Tensor,
                            clock: torch.Tensor | None, leads: int):
        """Member forecasts (N, leads, B, Y, X) and the residual net's ln s^2 (N, leads, Y, X).

        frames: (N, T, Y, X) the true frames up to and including each init, normalised, land
        0 (fewer than K: the first is repeated before them); water: (Y, X) float 0/1; clock:
        None or (N, T + leads - 1, 4), the clock of those frames and of leads 1..leads-1.
        """
        cfg = self.members.config
        k, b = cfg.context, cfg.members
        n, t, ny, nx = frames.shape
        if t < k:
            frames = torch.cat([frames[:, :1].expand(-1, k - t, -1, -1), frames], 1)
        history = frames[:, -k:, None].expand(-1, -1, b, -1, -1)  # each member's own
        mean_history = frames[:, -k:, None]  # the truth, then the ensemble mean
        water_m, water_r = water.expand(n, b, ny, nx), water.expand(n, 1, ny, nx)
        preds, log_vars = [], []
        for done in range(0, leads, cfg.leads):  # one block of L leads per pass
            init_clock = None if clock is None else clock[:, t - 1 + done, None]  # (N, 1, 4)
            block = self.members(history, water_m,
                                 None if clock is None else init_clock.expand(-1, b, -1))
            mean = block.mean(2, keepdim=True)
            log_vars.append(self.residual(mean_history, water_r, init_clock, mean)[:, :, 0])
            preds.append(block)
            history = torch.cat([history, block], 1)[:, -k:]
            mean_history = torch.cat([mean_history, mean], 1)[:, -k:]
        return torch.cat(preds, 1)[:, :leads], torch.cat(log_vars, 1)[:, :leads]
