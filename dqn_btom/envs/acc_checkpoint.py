"""Whether a trained ACC's checkpoint fits the ACC env it is asked to drive, in one line where not."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict
from typing import Any

from dqn_btom.envs.acc import ACCConfig


def check_fits(
    trained: Mapping[str, Any] | None, acc: ACCConfig, gap_range: tuple[float, float] | None, where: str
) -> None:
    """Fail in one line where ``acc`` is not the ACC env the checkpoint learnt in: a checkpoint of another
    kind (an assistant's, a Gym env's), or another camera, action set, decision period, frame stack or
    exposure — naming both values whole and the overrides that make this env fit — or set gaps outside its
    range."""
    if trained is None:
        return  # a checkpoint from before env configs were recorded: the weights' shapes still decide
    if "world" not in trained or "accelerations" not in trained:
        kind = "an assistant's (agent=acca)" if "driver" in trained else "not an ACC's"
        raise ValueError(f"acc_checkpoint {where} is {kind} checkpoint: give the best.pt of an agent=acc run")
    now = asdict(acc)
    checks = {
        "world.camera": (trained["world"]["camera"], now["world"]["camera"]),
        "accelerations": (list(trained["accelerations"]), list(now["accelerations"])),
        "decision_period": (trained["decision_period"], now["decision_period"]),
        "frame_stack": (trained["frame_stack"], now["frame_stack"]),
        "exposure_frames": (trained.get("exposure_frames", 1), now["exposure_frames"]),
    }
    for key, (then, here) in checks.items():
        if then != here:
            fix = " ".join(_overrides(f"agent.env.acc.{key}", then, here))
            raise ValueError(
                f"acc_checkpoint {where} was trained with acc.{key}={then}, this env has {here}; "
                f"{fix} fits it"
            )
    low, high = trained["set_gap_range"]
    if gap_range is not None and not (low - 1e-9 <= gap_range[0] and gap_range[1] <= high + 1e-9):
        raise ValueError(
            f"acc_checkpoint {where} was trained on set gaps [{low}, {high}] s; "
            f"the assistant would set [{gap_range[0]}, {gap_range[1]}] s"
        )


def _overrides(key: str, then: Any, here: Any) -> list[str]:
    """The ``key=value`` overrides that turn ``here`` into ``then`` (per sub-key of a mapping)."""
    if isinstance(then, Mapping) and isinstance(here, Mapping):
        return [f"{key}.{k}={v}" for k, v in then.items() if here.get(k) != v]
    value = f"[{','.join(str(v) for v in then)}]" if isinstance(then, list) else then
    return [f"{key}={value}"]
