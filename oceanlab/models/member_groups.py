"""Ensemble members in contiguous groups: the groups' bounds, joining group nets into one and
splitting a net into its members.

A vectorised net of any member family (``oceanlab.models.archs``) holds its members side by
side: every parameter's first axis is member-major (grouped convolutions, per-member norms), so
the nets of consecutive member groups concatenate, axis 0 of every parameter, into the net of
all their members (``join_members``), and member ``b`` of a net owns chunk ``b`` of axis 0 of
every parameter (``split_members``, its inverse).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn


def group_bounds(members: int, groups: int) -> list[tuple[int, int]]:
    """``groups`` contiguous ranges ``[b0, b1)`` covering members ``0..members-1``, sizes
    differing by at most one (the first groups take the extra members)."""
    if not 1 <= groups <= members:
        raise ValueError(f"member groups must lie in 1..{members} (the members), got {groups}")
    edges = np.concatenate([[0], np.cumsum([len(g) for g in np.array_split(range(members),
                                                                         groups)])])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def join_members(nets: list[nn.Module], delta: bool | None = None) -> nn.Module:
    """One net with the members of ``nets`` in order (same family and architecture apart from
    ``members``, and from ``delta`` when it is given: the joined net's ``delta``); its weights
    are copies, on the CPU, in the first net's dtype. The global torch random state is left as
    it was."""
    if not nets:
        raise ValueError("join_members needs at least one net")
    first = nets[0].config
    if delta is not None:
        first = dataclasses.replace(first, delta=delta)
    for net in nets[1:]:
        other = net.config if delta is None else dataclasses.replace(net.config, delta=delta)
        if dataclasses.replace(other, members=first.members) != first:
            raise ValueError(f"cannot join nets of different architectures: {first} and "
                             f"{net.config}")
    config = dataclasses.replace(first, members=sum(net.config.members for net in nets))
    with torch.random.fork_rng(devices=[]):  # its initial weights are replaced at once
        joined = type(nets[0])(config)
    states = [net.state_dict() for net in nets]
    joined.load_state_dict({key: torch.cat([state[key].detach().cpu() for state in states])
                            for key in states[0]})
    return joined.to(next(nets[0].parameters()).dtype)


def split_members(net: nn.Module) -> list[nn.Module]:
    """The members of a net of any member family as separate 1-member nets of its class, with
    copies of their weights (member ``b``: chunk ``b`` of axis 0 of every parameter and
    buffer), on the CPU, in the net's dtype; ``join_members`` of them is the net again. The
    global torch random state is left as it was."""
    b = net.config.members
    single = dataclasses.replace(net.config, members=1)
    state = {key: value.detach().cpu() for key, value in net.state_dict().items()}
    for key, value in state.items():
        if value.ndim == 0 or value.shape[0] % b:
            raise ValueError(f"{key} of shape {tuple(value.shape)} is not member-major over "
                             f"{b} members")
    dtype = next(net.parameters()).dtype
    nets = []
    for m in range(b):
        with torch.random.fork_rng(devices=[]):  # its initial weights are replaced at once
            one = type(net)(single)
        one.load_state_dict({key: value.chunk(b, 0)[m].clone() for key, value in state.items()})
        nets.append(one.to(dtype))
    return nets
