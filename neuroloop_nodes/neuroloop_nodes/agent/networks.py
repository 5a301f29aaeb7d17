"""Actor and critic MLPs (ReLU hidden layers; the actor ends in tanh * max_action)."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["mlp", "Actor", "Critic"]


def mlp(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, h), nn.ReLU(inplace=True)]  # in place: one 256x256 buffer fewer per layer
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """pi(o, g): normalised [obs, goal] -> action in [-max_action, max_action]."""

    def __init__(self, in_dim: int, action_dim: int, hidden: tuple[int, ...], max_action: float = 1.0) -> None:
        super().__init__()
        self.net = mlp(in_dim, hidden, action_dim)
        self.max_action = max_action

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.max_action * torch.tanh(self.net(x))


class Critic(nn.Module):
    """Q(o, g, u): normalised [obs, goal] and action / max_action -> scalar."""

    def __init__(self, in_dim: int, action_dim: int, hidden: tuple[int, ...], max_action: float = 1.0) -> None:
        super().__init__()
        self.net = mlp(in_dim + action_dim, hidden, 1)
        self.max_action = max_action

    def forward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([x, u / self.max_action], dim=-1)).squeeze(-1)
