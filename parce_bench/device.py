"""Where the networks run: the ``device`` option (``auto``, ``cpu`` or ``cuda``).

Training, fitting, scoring and mapping run on the chosen device; data loading, segmentation
and the simulator stay on the CPU. The rule every plugin follows: a tensor made from a numpy
array goes to the device of the network that reads it (:func:`device_of`); scores and maps
are brought back to the CPU, and a saved fit is read onto the CPU and its tensors moved to
the device on load. On the CPU every such move is a no-op, so CPU results do not depend on
this module.
"""

from __future__ import annotations

import torch
from torch import nn

from parce_bench.errors import ConfigError

#: The values of the ``device`` option.
DEVICES = ("auto", "cpu", "cuda")


def resolve_device(name: str) -> torch.device:
    """The torch device ``name`` stands for: ``auto`` is CUDA when available, else the CPU.

    Raises:
        ConfigError: for ``cuda`` on a machine where torch finds no CUDA device, or a name
            outside :data:`DEVICES`.
    """
    if name not in DEVICES:
        raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {name!r}.")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            "device=cuda, but torch finds no CUDA device on this machine (torch "
            f"{torch.__version__}, CUDA build {torch.version.cuda or 'none'}); use device=cpu "
            "or device=auto."
        )
    return torch.device(name)


def device_of(net: nn.Module) -> torch.device:
    """The device ``net``'s parameters are on (the CPU for a network without any)."""
    for parameter in net.parameters():
        return parameter.device
    return torch.device("cpu")


def device_key(device: torch.device) -> dict[str, str]:
    """What a cache key adds for results computed on ``device``: nothing on the CPU (a CPU
    key has the layout it had before the option), else its type, since a GPU's float
    kernels give other weights and scores than the CPU's."""
    return {} if device.type == "cpu" else {"device": device.type}
