"""What a result was measured on: the CPU, torch's thread count and the versions. Other CPUs give other
numbers for the same seed (torch picks its kernels by CPU), so a result names its machine."""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

import torch
from stable_baselines3.common.utils import get_device


def cpu_name() -> str:
    """The CPU's model name (Linux's ``/proc/cpuinfo``), else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe_machine(device: str | torch.device | None = None) -> dict[str, Any]:
    """``{"cpu", "cores", "threads", "torch", "python"}`` of this process (threads: torch's, now), and ``device``
    when given (SB3's ``"auto"`` resolved): ``cpu``, or the accelerator's type and name, e.g. ``cuda (NVIDIA H100)``."""
    machine = {"cpu": cpu_name(), "cores": os.cpu_count(), "threads": torch.get_num_threads(),
               "torch": torch.__version__, "python": platform.python_version()}
    if device is not None:
        resolved = get_device(device)
        machine["device"] = (f"{resolved.type} ({torch.cuda.get_device_name(resolved)})" if resolved.type == "cuda"
                             else resolved.type)
    return machine


def machine_line(machine: dict[str, Any]) -> str:
    """One line for a report, e.g. ``AMD EPYC 7B13, 2 cores, 1 torch thread(s), torch 2.13.0, Python 3.11.9``, and
    the accelerator after it where one trained (``, on cuda (NVIDIA H100)``)."""
    device = machine.get("device")
    accelerator = f", on {device}" if device not in (None, "cpu") else ""
    return (f"{machine['cpu']}, {machine['cores']} cores, {machine['threads']} torch thread(s), "
            f"torch {machine['torch']}, Python {machine['python']}{accelerator}")
