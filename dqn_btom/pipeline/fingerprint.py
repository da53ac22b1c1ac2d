"""A machine's numerics, as short hashes: a seed fixes a run only where these agree.

The machine line ("AMD EPYC, x86_64, AVX2") names a model and its vector units, but one model name covers
several generations, and the libraries pick their kernels (and so the order of each floating-point sum)
by more than that. One rounding difference in a render or an update grows into another ACC: the same
seed trains different wet ACCs on an AVX2 and an AVX-512 EPYC (docs/notebook/learned_acc.md, "The same
seed, another EPYC"). So every reproduction records these hashes beside the machine line. Two machines
whose hashes differ will not give the same runs from the same seed. Equal hashes are necessary for
that, but they do not prove it.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:12]


def cpu_fields(cpuinfo: str | None = None) -> dict[str, str]:
    """The first processor's block of ``/proc/cpuinfo`` (or of ``cpuinfo``), key -> value; empty where
    there is none."""
    if cpuinfo is None:
        try:
            cpuinfo = Path("/proc/cpuinfo").read_text()
        except OSError:
            return {}
    fields: dict[str, str] = {}
    for line in cpuinfo.splitlines():
        if not line.strip():
            break  # the first processor's block only
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    return fields


def cpu_id(cpuinfo: str | None = None) -> str:
    """The first CPU's vendor, family, model and stepping, and its cache size, from ``/proc/cpuinfo``
    ("AuthenticAMD family 26 model 2 stepping 1, 1024 KB cache"); "unknown" where there is none."""
    fields = cpu_fields(cpuinfo)
    wanted = ("vendor_id", "cpu family", "model", "stepping")
    if not all(k in fields for k in wanted):
        return "unknown"
    vendor, family, model, stepping = (fields[k] for k in wanted)
    line = f"{vendor} family {family} model {model} stepping {stepping}"
    return line + (f", {fields['cache size']} cache" if "cache size" in fields else "")


def numerics() -> dict[str, str]:
    """:func:`_numerics`, computed once a process."""
    return dict(_numerics())


def elsewhere(record: Mapping[str, Any]) -> str | None:
    """A line for a finished run reused here that another machine's numerics trained (None where this
    machine's did, or the run predates the record): its numbers are that machine's, not this one's."""
    found = record.get("trained_on")
    if not isinstance(found, Mapping) or found.get("numerics") == numerics():
        return None
    return (
        f"  trained on other numerics ({found.get('machine', '?')}; {found.get('cpu', '?')}): the same seed "
        "trains another run here, so its numbers are that machine's"
    )


@functools.cache
def _numerics() -> dict[str, str]:
    """Hashes of what a training run is made of, each from fixed inputs: ``render`` (a wet-sunset ACC
    observation after a few decisions: OpenCV's blur and noise), ``forward`` (the default Q-network's
    values on it: the convolution kernels) and ``update`` (its weights after one Adam step)."""
    import torch

    from dqn_btom.dqn.networks import NetworkConfig, QNetwork
    from dqn_btom.envs import ACCConfig, ACCEnv
    from dqn_btom.world import WorldConfig

    env = ACCEnv(ACCConfig(world=WorldConfig(weather="wet_sunset", lead="sinusoidal")))
    obs, _ = env.reset(seed=0)
    for action in (0, len(env.config.accelerations) - 1, 1):
        obs, *_ = env.step(action)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a run's kernels at ``threads=1``, the grid's setting
    try:
        torch.manual_seed(0)
        net = QNetwork(env.observation_space, int(env.action_space.n), NetworkConfig())
        q = net({k: torch.as_tensor(np.stack([v, v])) for k, v in obs.items()})
        optimiser = torch.optim.Adam(net.parameters(), lr=1e-3)
        q.square().mean().backward()
        optimiser.step()
        weights = [p.detach().numpy() for p in net.parameters()]
        return {"render": _digest(obs["image"]), "forward": _digest(q.detach().numpy()),
                "update": _digest(*weights)}  # fmt: skip
    finally:
        torch.set_num_threads(threads)
