"""Member families by name: ``ARCHS`` maps an architecture name to its config and net class
(a plain dict, as OpenSTL's ``method_maps``).

``convlstm`` (the paper's, recurrent: rolled out one frame at a time) is the default;
``simvp`` and ``unet`` are direct multi-lead nets (``oceanlab.models.direct``). Every family
holds B members in one net whose parameters are member-major on their first axis, so members
are joined, split, selected and stored the same way whatever the family.
"""

from __future__ import annotations

from dataclasses import dataclass

from torch import nn

from oceanlab.models.convlstm import ConvLSTMConfig, ConvLSTMNet
from oceanlab.models.direct import DirectNet
from oceanlab.models.simvp import SimVPConfig, SimVPNet
from oceanlab.models.unet import UNet, UNetConfig

DEFAULT_ARCH = "convlstm"


@dataclass(frozen=True)
class Family:
    """One member family: its config dataclass and its net class (``net(config)``)."""

    config: type
    net: type[nn.Module]


ARCHS: dict[str, Family] = {
    "convlstm": Family(ConvLSTMConfig, ConvLSTMNet),
    "simvp": Family(SimVPConfig, SimVPNet),
    "unet": Family(UNetConfig, UNet),
}


def family(arch: str) -> Family:
    """The family named ``arch``; ValueError naming the known ones otherwise."""
    if arch not in ARCHS:
        raise ValueError(f"unknown architecture {arch!r}; choose from {sorted(ARCHS)}")
    return ARCHS[arch]


def arch_of(config) -> str:
    """The name of the family whose config ``config`` is."""
    for name, fam in ARCHS.items():
        if type(config) is fam.config:
            return name
    raise ValueError(f"{type(config).__name__} is no member family's config")


def build_net(config) -> nn.Module:
    """A new net of ``config``'s family."""
    return ARCHS[arch_of(config)].net(config)


def config_from_dict(arch: str, d: dict):
    """The config of family ``arch`` from its ``to_dict``."""
    return family(arch).config.from_dict(d)


def is_direct(arch: str) -> bool:
    """Whether family ``arch`` writes all leads in one pass (a ``DirectNet``)."""
    return issubclass(family(arch).net, DirectNet)
