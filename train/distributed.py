"""Process layout: single process, or ``torchrun`` DDP (gloo on CPU, NCCL on CUDA); device and threads.

``torchrun --nproc_per_node=N -m train.run ...`` sets ``RANK``/``WORLD_SIZE``/``LOCAL_RANK``/
``LOCAL_WORLD_SIZE``; :func:`init_distributed` reads them. Only rank 0 writes files and shows
progress; every rank trains on its own share of the data (:mod:`train.data`).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as dist

from common.errors import ConfigError

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class DistInfo:
    """Attributes: rank, world_size, local_rank, local_world_size (1 process: 0, 1, 0, 1)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    local_world_size: int = 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def select_device(setting: str, local_rank: int) -> torch.device:
    """``auto`` -> this rank's CUDA device if there is one, else CPU.

    Raises:
        ConfigError: CUDA requested but unavailable.
    """
    if setting == "auto":
        setting = "cuda" if torch.cuda.is_available() else "cpu"
    if setting.startswith("cuda"):
        if not torch.cuda.is_available():
            raise ConfigError("device", f"{setting!r} requested but CUDA is not available")
        return torch.device(setting if ":" in setting else f"cuda:{local_rank}")
    return torch.device("cpu")


def init_distributed(device: torch.device) -> DistInfo:
    """Join the process group when launched by torchrun (no-op otherwise)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistInfo()
    info = DistInfo(
        rank=int(os.environ["RANK"]), world_size=world, local_rank=int(os.environ.get("LOCAL_RANK", "0")),
        local_world_size=int(os.environ.get("LOCAL_WORLD_SIZE", str(world))),
    )
    if not dist.is_initialized():
        if device.type == "cuda":
            torch.cuda.set_device(device)
        dist.init_process_group(backend="nccl" if device.type == "cuda" else "gloo")
    log.info("DDP rank %d/%d (local %d), backend %s", info.rank, world, info.local_rank, dist.get_backend())
    return info


def shutdown_distributed() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def set_threads(setting: int | None, info: DistInfo) -> int:
    """Torch intra-op threads of this process: the setting, else usable cores / local ranks."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    threads = setting or max(1, cores // info.local_world_size)
    torch.set_num_threads(threads)
    return threads


def all_reduce_sum(values: Sequence[float], info: DistInfo, device: torch.device) -> list[float]:
    """Element-wise sum over ranks (identity in a single process)."""
    if not info.enabled:
        return [float(v) for v in values]
    tensor = torch.tensor(list(values), dtype=torch.float64, device=device)
    dist.all_reduce(tensor)
    return tensor.tolist()


def barrier(info: DistInfo) -> None:
    """Wait for every rank (no-op in a single process)."""
    if info.enabled:
        dist.barrier()


def broadcast_object(obj: Any, info: DistInfo) -> Any:
    """Rank 0's ``obj`` on every rank."""
    if not info.enabled:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def check_in_sync(model: torch.nn.Module, info: DistInfo, device: torch.device) -> None:
    """Raise if ranks hold different weights (DDP keeps them equal; this catches misuse)."""
    if not info.enabled:
        return
    local = torch.stack([p.detach().double().sum() for p in model.parameters()]).to(device)
    ref = local.clone()
    dist.broadcast(ref, src=0)
    if not torch.equal(local, ref):
        raise RuntimeError(f"rank {info.rank}: weights differ from rank 0's")
