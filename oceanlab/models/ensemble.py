"""Bootstrapped ensemble with residual-variance net and per-lead calibration (eqs. 13-17).

The B members are one vectorised net of a member family (``oceanlab.models.archs``: the
paper's ConvLSTM by default, grouped convolutions), the residual net one net of the same
family. A direct multi-lead family (``DirectNet``) reads the ``context`` true frames up to
each init and writes all leads at once (``DirectForecast``; its residual net also reads the
ensemble-mean forecasts), then step 4 below. A ConvLSTM forecast:

1. runs the members and the residual net (as one grouped net, ``JointNet``) from a zero state
   over the ``context`` true frames up to and including each init (teacher forcing), all
   inits of a chunk in one batch: the regime the members were trained in (``warmup`` true
   frames from a zero state; a bundle's forecaster uses its training warmup). Carrying one
   state through a whole video instead is a regime the members never saw in training, where
   their rollouts can drift;
2. rolls every member out autoregressively from each init (its own prediction becomes its next
   input);
3. rolls the residual net out on the members' mean rollout: at lead ``k`` it has seen the true
   frames up to ``init`` and the ensemble-mean forecasts of leads ``1..k-1`` and predicts
   ``ln s_eps^2`` of lead ``k``. (The paper's net is one-step only; this is our roll-out rule.)
4. std = sqrt(model var + residual var), model var = members' spread around their mean (ddof=1);
   the calibrated variant multiplies lead ``k``'s std by the factor ``c_k`` fitted on the
   validation split so that mean +/- std covers 68.27% of validation cells, and its forecasts
   carry the calibrated distribution of their standardised errors (``errors``, a
   ``QuantileMap`` fitted on the same cells and stored in the bundle component).

``precision="bf16"`` runs the convolutions in bfloat16 (``torch.autocast``; oneDNN's AMX kernels
on CPUs that have them), keeping the cell states and outputs in float32; its speed and its
departure from float32 are measured by ``benchmarks/bench_ensemble.py``. The default is float32.

Inputs to the nets are ``[normalised SST (land 0), water mask]`` plus, when the config says
``clock``, sin/cos of each input frame's hour of day and day of year (future frames' times
are the init time plus multiples of the frame spacing).
"""

from __future__ import annotations

import hashlib
import threading

import numpy as np
import torch
from torch import nn

from oceanlab.constants import DEFAULT_LEADS
from oceanlab.data.videos import Normaliser, Video
from oceanlab.distribution import QuantileMap
from oceanlab.forecast import Forecast
from oceanlab.models import register
from oceanlab.models.archs import DEFAULT_ARCH, arch_of, build_net, config_from_dict
from oceanlab.models.convlstm import (
    ConvLSTMNet,
    clock_features,
    float32_arrays,
    stack_inputs,
    with_lead,
)
from oceanlab.models.direct import DirectNet
from oceanlab.models.direct_forecast import DirectForecast
from oceanlab.models.member_groups import join_members
from oceanlab.registry import Bundle, BundleError

COMPONENT = "ensemble"
VAR_FLOOR = 1e-6  # floor of the residual variance, normalised units squared
PRECISIONS = ("fp32", "bf16")
DEFAULT_CONTEXT = 8  # true frames per init, from a zero state: the cpu preset's training warmup


def residual_variance(log_var: torch.Tensor) -> torch.Tensor:
    """The residual net's output ln s^2 -> s^2 with a floor (normalised units squared)."""
    return torch.exp(log_var.float().clamp(max=20.0)) + VAR_FLOOR


def spread(preds: torch.Tensor, dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Ensemble mean and model variance (ddof=1, around the mean) along ``dim``."""
    mean = preds.mean(dim)
    var = preds.var(dim, correction=1) if preds.shape[dim] > 1 else torch.zeros_like(mean)
    return mean, var


class EnsembleForecaster:
    """``Forecaster`` of the bootstrap ensemble. ``calibration`` (per-lead std factors) is
    ``None`` for raw bands; ``errors`` (None: Gaussian) is the distribution of standardised
    errors its forecasts carry. ``members`` and ``residual`` are nets of one member family;
    a direct family reads its own ``config.context`` frames (``context`` applies to the
    ConvLSTM)."""

    def __init__(self, members: nn.Module, residual: nn.Module, normaliser: Normaliser,
                 calibration: np.ndarray | None, name: str = "ensemble", chunk: int = 4,
                 context: int | None = DEFAULT_CONTEXT, precision: str = "fp32",
                 errors: QuantileMap | None = None):
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        self.members, self.residual = members.eval(), residual.eval()
        self.core()  # fails now, not at the first forecast, if the nets do not fit together
        self.normaliser = normaliser
        self.calibration = None if calibration is None else np.asarray(calibration, np.float32)
        self.name = name
        self.chunk = chunk  # inits per batch (4 ran fastest on 2 CPU cores: bench_ensemble)
        # true frames up to each init it starts from (None: all)
        self.context = members.config.context if isinstance(members, DirectNet) else context
        self.precision = precision
        self.errors = errors
        self.rollout = LastRollout()

    @property
    def n_members(self) -> int:
        return self.members.config.members

    def forecast(self, video: Video, inits: np.ndarray, leads: int = DEFAULT_LEADS) -> Forecast:
        """Forecast leads ``1..leads`` from every init (uses frames ``0..init`` only)."""
        inits = np.atleast_1d(np.asarray(inits, dtype=np.int64))
        if inits.size == 0 or inits.min() < 0 or inits.max() >= video.n_frames:
            raise ValueError(f"inits must lie in 0..{video.n_frames - 1}, got {inits}")
        if leads < 1:
            raise ValueError(f"leads must be >= 1, got {leads}")
        mean, member_preds, resid_var = self.rollout.get(self, video, inits, leads)
        std = np.sqrt(spread_var(member_preds) + resid_var)
        if self.calibration is not None:
            std = std * self.lead_factors(leads)[None, :, None, None]
        land = ~video.mask
        samples = self.normaliser.inverse(member_preds)
        samples[:, :, :, land] = np.nan
        mean_c = self.normaliser.inverse(mean)
        std_c = (std * self.normaliser.scale).astype(np.float32)
        mean_c[:, :, land] = np.nan
        std_c[:, :, land] = np.nan
        return Forecast(mean_c, std_c, inits, self.name, samples=samples, times=video.times,
                        lat=video.lat, lon=video.lon,
                        attrs={"members": self.n_members,
                               "calibrated": int(self.calibration is not None)},
                        errors=self.errors)

    def lead_factors(self, leads: int) -> np.ndarray:
        """Calibration factor per lead; leads past the calibrated ones reuse the last factor."""
        c = self.calibration
        return np.concatenate([c, np.repeat(c[-1:], max(0, leads - c.size))])[:leads]

    def clock(self, times: np.ndarray) -> torch.Tensor | None:
        """Clock input channels (1, time, 1, 4) of frames at ``times``, if the nets use them."""
        if not self.members.config.clock:
            return None
        device = next(self.members.parameters()).device
        return torch.as_tensor(clock_features(times), device=device)[None, :, None]

    def core(self) -> RecurrentForecast | DirectForecast:
        """The family's ``forecast_normalised`` over these members and residual net."""
        if isinstance(self.members, DirectNet):
            return DirectForecast(self.members, self.residual)
        return RecurrentForecast(JointNet(self.members, self.residual))

    def rollout_normalised(self, video: Video, inits: np.ndarray, leads: int):
        """Sorted ``inits`` -> member rollouts (init, member, lead, y, x), ensemble mean
        (init, lead, y, x) and residual variance (init, lead, y, x), normalised units."""
        device = next(self.members.parameters()).device
        with torch.no_grad(), torch.autocast(device.type, dtype=torch.bfloat16,
                                             enabled=self.precision == "bf16"):
            return self._rollout(self.core(), video, inits, leads, device)

    def _rollout(self, core: RecurrentForecast | DirectForecast, video: Video,
                 inits: np.ndarray, leads: int, device: torch.device):
        water = torch.as_tensor(video.mask, dtype=torch.float32, device=device)
        context = int(inits.max()) + 1 if self.context is None else self.context
        starts = np.maximum(inits - context + 1, 0)  # each init's first true frame
        used = slice(int(starts.min()), int(inits.max()) + 1)  # the frames the nets read
        frames = torch.as_tensor(self.normaliser.transform(video.frames[used]), device=device)
        clock = self.clock(video.times[used])  # (1, T, 1, 4) or None
        step = frame_step(video.times)
        member_preds = resid = None  # (init, member, lead, y, x), (init, lead, y, x)
        for first in range(0, inits.size, self.chunk):
            chunk, chunk_starts = inits[first:first + self.chunk], starts[first:first + self.chunk]
            future = video.times[chunk][:, None] + step * np.arange(1, leads)
            clock_f = self.clock(future.reshape(-1))
            clock_f = (None if clock_f is None else  # (init, lead - 1, 4); empty for 1 lead
                       clock_f.reshape(chunk.size, leads - 1, clock_f.shape[-1]))
            lengths = chunk + 1 - chunk_starts  # true frames per init
            for length in np.unique(lengths):  # inits with as many true frames, in one batch
                rows = np.flatnonzero(lengths == length)
                frame_ids = torch.as_tensor(chunk_starts[rows, None] - used.start
                                            + np.arange(length), device=device)
                window_clock = None if clock is None else torch.cat(
                    [clock[0, frame_ids, 0], clock_f[torch.as_tensor(rows, device=device)]], 1)
                preds, log_var = core.forecast_normalised(frames[frame_ids], water,
                                                          window_clock, leads)
                preds = preds.float().transpose(1, 2).cpu().numpy()
                if member_preds is None:  # written in place: one copy of the largest array
                    member_preds = np.empty((inits.size, *preds.shape[1:]), np.float32)
                    resid = np.empty((inits.size, *preds.shape[2:]), np.float32)
                member_preds[first + rows] = preds
                resid[first + rows] = residual_variance(log_var).cpu().numpy()
        return member_preds.mean(1), member_preds, resid


class RecurrentForecast:
    """``forecast_normalised`` of ConvLSTM members and residual net (``JointNet``): warm up
    from a zero state on the true frames, then roll out autoregressively (``roll_out``)."""

    def __init__(self, joint: JointNet):
        self.joint = joint

    def forecast_normalised(self, frames: torch.Tensor, water: torch.Tensor,
                            clock: torch.Tensor | None, leads: int):
        """Member forecasts (N, leads, B, Y, X) and the residual net's ln s^2 (N, leads, Y, X).

        frames: (N, T, Y, X) the true frames up to and including each init, normalised, land
        0; water: (Y, X) float 0/1; clock: None or (N, T + leads - 1, 4), the clock of those
        frames and of leads 1..leads-1.
        """
        t, b = frames.shape[1], self.joint.b
        water = water[None]
        x = stack_inputs(frames[:, :, None], water[:, None],
                         None if clock is None else clock[:, :t, None])  # (N, T, 1, C, Y, X)
        pred_m, pred_r, state = self.joint(x.expand(-1, -1, b + 1, -1, -1, -1), None)
        return roll_out(self.joint, state, pred_m[:, -1], pred_r[:, -1], water, leads,
                        None if clock is None else clock[:, t:, None])


class JointNet:
    """The B members and the residual net as one (B + 1)-member grouped net (member B is the
    residual net), so every recurrent step of a forecast is one call. It holds copies of the
    weights (made per rollout, about a millisecond); same outputs as calling the two nets, to
    float rounding."""

    def __init__(self, members: ConvLSTMNet, residual: ConvLSTMNet):
        self.b, self.config = members.config.members, members.config
        self.members, self.residual, self.net = members, residual, None
        if self.config.advect or residual.config.lead_channel:  # heads or inputs differ
            return
        device = next(members.parameters()).device
        try:
            self.net = join_members([members, residual], delta=False).to(device).eval()
        except ValueError as err:
            raise ValueError(f"the members and the residual net need the same architecture: "
                             f"{err}") from None

    def __call__(self, x: torch.Tensor, state, lead: int = 1):
        """x (N, T, B + 1, C, Y, X) -> member predictions (N, T, B, Y, X), the residual net's
        ln s^2 (N, T, Y, X) and the state (opaque: hand it back on the next call). ``lead``:
        the lead these outputs forecast (1 after true frames), for a residual net that is
        told it (``ConvLSTMConfig.lead_channel``)."""
        if self.net is None:
            member_state, residual_state = (None, None) if state is None else state
            preds, member_state = self.members(x[:, :, :self.b], member_state)
            log_var, residual_state = self.residual(
                with_lead(x[:, :, self.b:], self.residual, lead), residual_state)
            return preds, log_var[:, :, 0], (member_state, residual_state)
        out, state = self.net(x, state)
        preds = out[:, :, :self.b]
        if self.config.delta:
            preds = preds / self.config.sst_gain + x[:, :, :self.b, 0]
        return preds, out[:, :, self.b], state


class LastRollout:
    """Remembers the last rollout, so forecasters sharing one network (``ensemble`` and
    ``ensemble-raw``) compute it once for the same video, inits and leads. Thread-safe: one
    rollout is computed at a time, so a thread asking for the rollout another is computing
    waits for it instead of computing it again, and no thread gets another's."""

    def __init__(self):
        self._lock = threading.Lock()
        self._last = (None, None)  # (key, value), replaced as one

    def __getstate__(self) -> dict:
        return {}  # a copy (another process's forecaster) starts empty, with its own lock

    def __setstate__(self, state: dict) -> None:
        self.__init__()

    def clear(self) -> None:
        """Forget the last rollout, so the next ``get`` computes one (a timing of the rollout, or
        of another ``precision`` or ``chunk``, which the key does not hold)."""
        with self._lock:
            self._last = (None, None)

    def get(self, forecaster: EnsembleForecaster, video: Video, inits: np.ndarray, leads: int):
        """(mean, member rollouts, residual variance) in the order of ``inits``."""
        digest = hashlib.sha1(np.ascontiguousarray(video.frames).view(np.uint8)).hexdigest()
        key = (digest, video.times[0], inits.tobytes(), leads)
        with self._lock:
            last_key, value = self._last
            if key != last_key:
                order = np.argsort(inits, kind="stable")
                mean, member_preds, resid_var = forecaster.rollout_normalised(
                    video, inits[order], leads)
                back = np.argsort(order, kind="stable")
                value = (mean[back], member_preds[back], resid_var[back])
                self._last = (key, value)
            return value


def spread_var(member_preds: np.ndarray) -> np.ndarray:
    """Model variance (init, lead, y, x) from member rollouts (init, member, lead, y, x)."""
    if member_preds.shape[1] < 2:
        return np.zeros_like(member_preds[:, 0])
    return member_preds.var(1, ddof=1)


def frame_step(times: np.ndarray) -> np.timedelta64:
    """The time between frames (the median spacing; 6 hours for a single frame)."""
    if times.size < 2:
        return np.timedelta64(6, "h")
    return np.median(np.diff(times).astype("timedelta64[s]").astype(np.int64)).astype(
        "timedelta64[s]")


def roll_out(joint: JointNet, state, first_m: torch.Tensor, first_r: torch.Tensor,
             water: torch.Tensor, leads: int, clock: torch.Tensor | None = None):
    """Autoregressive rollout from a state whose lead-1 outputs are ``first_m`` (N, B, Y, X)
    (members) and ``first_r`` (N, Y, X) (residual net); ``clock`` (N, leads - 1, 1, 4) of the
    fed frames or None. Returns member predictions (N, lead, B, Y, X) and the residual net's
    ln s^2 (N, lead, Y, X). Each member is fed its own predictions, the residual net the
    members' mean."""
    n, b = first_m.shape[:2]
    water = water.expand(n, b + 1, -1, -1)
    preds, log_vars = [first_m], [first_r]
    for k in range(leads - 1):
        last = preds[-1]
        fed = torch.cat([last, last.mean(1, keepdim=True)], 1)[:, None]  # (N, 1, B + 1, Y, X)
        clock_k = None if clock is None else clock[:, k:k + 1].expand(-1, -1, b + 1, -1)
        out_m, out_r, state = joint(stack_inputs(fed, water, clock_k), state, lead=k + 2)
        preds.append(out_m[:, 0])
        log_vars.append(out_r[:, 0])
    return torch.stack(preds, 1), torch.stack(log_vars, 1)


# --- bundle component -------------------------------------------------------------------------

def to_component(members: nn.Module, residual: nn.Module, normaliser: Normaliser,
                 calibration: np.ndarray, extra: dict | None = None,
                 errors: QuantileMap | None = None) -> tuple[dict, dict]:
    """(config, arrays) for ``save_bundle``: weights as float32 CPU arrays whatever the nets'
    device and dtype; the family (``arch``), architecture and, when given, the calibrated
    distribution (``errors``) in config."""
    arrays = {f"members.{k}": v for k, v in float32_arrays(members).items()}
    arrays.update({f"residual.{k}": v for k, v in float32_arrays(residual).items()})
    config = {"arch": arch_of(members.config),
              "members_net": members.config.to_dict(), "residual_net": residual.config.to_dict(),
              "normaliser": normaliser.to_dict(),
              "calibration": [float(c) for c in np.asarray(calibration)],
              "var_floor": VAR_FLOOR, **(extra or {})}
    if errors is not None:
        config["errors"] = errors.to_config()
    return config, arrays


def _load_net(arch: str, config: dict, arrays: dict, prefix: str) -> nn.Module:
    try:
        net = build_net(config_from_dict(arch, config))
    except (TypeError, KeyError, ValueError) as err:
        raise BundleError(f"ensemble component: bad {prefix} architecture {config}: "
                          f"{err}") from None
    expected = net.state_dict()
    given = {k[len(prefix) + 1:]: v for k, v in arrays.items() if k.startswith(prefix + ".")}
    missing = sorted(set(expected) - set(given))
    extra = sorted(set(given) - set(expected))
    if missing or extra:
        raise BundleError(f"ensemble component: {prefix} weights do not match the architecture "
                          f"(missing {missing[:5]}, unexpected {extra[:5]})")
    for key, tensor in expected.items():
        if tuple(given[key].shape) != tuple(tensor.shape):
            raise BundleError(f"ensemble component: {prefix}.{key} has shape "
                              f"{tuple(given[key].shape)}, the architecture needs "
                              f"{tuple(tensor.shape)}")
    net.load_state_dict({k: torch.from_numpy(np.array(v, dtype=np.float32))
                         for k, v in given.items()})
    return net


def trained_context(train_config: dict | None) -> int:
    """True frames per init that the members were trained on: the rollout warmup, or all but
    the last frame of a next-frame window (``DEFAULT_CONTEXT`` when unknown)."""
    if not train_config:
        return DEFAULT_CONTEXT
    if train_config.get("objective") == "next-frame":
        return int(train_config["window"]) - 1
    return int(train_config.get("warmup", DEFAULT_CONTEXT))


def from_component(config: dict, arrays: dict, calibrated: bool = True,
                   name: str = "ensemble") -> EnsembleForecaster:
    """Rebuild the forecaster from a bundle component; ``BundleError`` if it does not fit."""
    for key in ("members_net", "residual_net", "normaliser", "calibration"):
        if key not in config:
            raise BundleError(f"ensemble component config lacks {key!r}")
    arch = config.get("arch", DEFAULT_ARCH)  # bundles from before the families: ConvLSTM
    members = _load_net(arch, config["members_net"], arrays, "members")
    residual = _load_net(arch, config["residual_net"], arrays, "residual")
    if residual.config.members != 1:
        raise BundleError("ensemble component: the residual net must have 1 member")
    calibration = np.asarray(config["calibration"], dtype=np.float32)
    if calibration.ndim != 1 or calibration.size == 0 or not np.all(calibration > 0):
        raise BundleError(f"ensemble component: bad calibration factors {config['calibration']}")
    errors = None
    if calibrated and "errors" in config:
        try:
            errors = QuantileMap.from_config(config["errors"])
        except (KeyError, ValueError) as err:
            raise BundleError(f"ensemble component: bad calibrated distribution: {err}") from None
    try:
        return EnsembleForecaster(members, residual, Normaliser.from_dict(config["normaliser"]),
                                  calibration if calibrated else None, name=name,
                                  context=trained_context(config.get("train_config")),
                                  errors=errors)
    except ValueError as err:
        raise BundleError(f"ensemble component: {err}") from None


def _load_shared(bundle: Bundle, calibrated: bool, name: str) -> EnsembleForecaster:
    """A forecaster on the bundle's one copy of the networks and of their last rollout."""
    key = "ensemble-forecaster"
    if key not in bundle.shared:
        bundle.shared[key] = from_component(*bundle.component(COMPONENT))
    base = bundle.shared[key]
    forecaster = EnsembleForecaster(base.members, base.residual, base.normaliser,
                                    base.calibration if calibrated else None, name=name,
                                    chunk=base.chunk, context=base.context,
                                    precision=base.precision,
                                    errors=base.errors if calibrated else None)
    forecaster.rollout = base.rollout
    return forecaster


@register("ensemble")
def load_calibrated(bundle: Bundle) -> EnsembleForecaster:
    """The ensemble with per-lead calibrated bands and, when the bundle has one, its calibrated
    distribution."""
    return _load_shared(bundle, calibrated=True, name="ensemble")


@register("ensemble-raw")
def load_raw(bundle: Bundle) -> EnsembleForecaster:
    """The ensemble with the paper's uncalibrated bands (the same networks and rollouts)."""
    return _load_shared(bundle, calibrated=False, name="ensemble-raw")
