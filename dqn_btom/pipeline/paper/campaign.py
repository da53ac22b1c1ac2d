"""The safety campaign of the paper grid's learned ACCs: a stage of ``make reproduce`` and of
``dqn-btom-safety`` (:mod:`dqn_btom.pipeline.paper.safety`).

Every lead preset in ``dqn_btom/conf/lead/`` (and a user's own ``DIR/lead/*.yaml``), every weather and seed
of the grid: the learned ACC through its shield, as it drives inside the ACCA, and the true-state
classical controller on the same actions, from the same starts (:mod:`dqn_btom.pipeline.safety`). The
drives per lead and weather are shared among the seeds. Its record, ``safety/campaign-seeds-*.json`` under the
grid's runs, is keyed by the ACCs' checkpoints (and their shields' perceptions), the leads' contents,
the drives and the shield."""

from __future__ import annotations

import json
import time
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from joblib import Parallel, delayed

from dqn_btom import presets
from dqn_btom.dqn import checkpoint
from dqn_btom.dqn.threads import use_threads
from dqn_btom.envs import ACCConfig, ACCEnv
from dqn_btom.envs.acc_policies import LearnedACC
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.envs.shield_perception import PERCEPTION_FILE, ShieldPerception
from dqn_btom.pipeline import launch, machine, runs
from dqn_btom.pipeline.evaluate import protocol_config
from dqn_btom.pipeline.paper.grid import Grid, acc_dir
from dqn_btom.pipeline.safety import (
    FLOOR_SHARE,
    SPEED_SPREAD,
    START_MARGIN,
    ClassicalOnActions,
    DriveRecord,
    ShieldedLearnedACC,
    draw_starts,
    run_drives,
)
from dqn_btom.pipeline.safety_summary import summarise
from dqn_btom.world import load_lead_profile

DURATION = 30.0  # s a drive: the ACCA's three intervals of 10 s
SEED_OFFSET = 50_000  # its drives replay no training or evaluation episode (pipeline/evaluate.py)


def leads(config_dirs: Sequence[str] = ()) -> dict[str, str]:
    """Name -> preset name or YAML path: the package's lead presets, then each ``DIR/lead/*.yaml``."""
    found = {name: name for name in presets.available("lead")}
    for folder in config_dirs:
        for path in sorted((Path(folder) / "lead").glob("*.yaml")):
            found[path.stem] = str(path)
    return found


def drive_config(best: Path, lead: str) -> ACCConfig:
    """The ACC's own env (camera, actions, period) behind ``lead``, its training's augmentations off."""
    trained = ACCConfig.from_mapping(checkpoint.load(best, required=("agent",))["env_config"])
    return protocol_config(
        trained,
        world=replace(trained.world, lead=lead),
        set_gap=None,
        time_limit=DURATION,
        max_steps=round(DURATION / trained.decision_period),
    )


@dataclass(frozen=True)
class Campaign:
    """What the campaign drives: the leads (name -> preset or YAML path), the drives per lead and
    weather (shared among the seeds) and the learned ACC's shield."""

    leads: dict[str, str]
    drives: int
    shield: ShieldConfig = field(default_factory=ShieldConfig)


@dataclass(frozen=True)
class CellDrives:
    """One weather and seed's drives (lead -> "learned" / "classical" -> records), its closest drive
    driven again with its trace, and that drive's rank (:func:`_closeness`) among the other cells'."""

    drives: dict[str, dict[str, list[DriveRecord]]]
    closest: dict[str, Any]
    closeness: tuple[bool, float, float]


def campaign_cell(
    best: Path, plan: Campaign, drives: int, seed: int, threads: int, classical: bool
) -> CellDrives:
    """One weather and seed's ACC behind every lead, and (``classical``) the classical controller from
    the same starts: it reads the true state, so one weather's drives stand for every weather's."""
    use_threads(threads)
    out: dict[str, dict[str, list[DriveRecord]]] = {}
    acc = None
    for name, spec in plan.leads.items():
        config = drive_config(best, spec)
        if acc is None:
            acc = LearnedACC(str(best), ACCEnv(config), shield=plan.shield)
        # each seed's share drives its own traffic, not the same starts three times
        seed_of = SEED_OFFSET + zlib.crc32(name.encode()) + seed
        starts = draw_starts(config, load_lead_profile(spec), drives, seed_of)
        out[name] = {"learned": run_drives(config, ShieldedLearnedACC.of(acc, config, plan.shield), starts)}
        if classical:
            out[name]["classical"] = run_drives(config, ClassicalOnActions(config, plan.shield), starts)
    # the cell's closest drive, driven again alone with its trace (a batch of one may round the Q-values
    # otherwise in the last bits), here where the ACC is loaded already
    lead, worst = min(((lead, r) for lead in plan.leads for r in out[lead]["learned"]), key=_closeness)
    config = drive_config(best, plan.leads[lead])
    (again,) = run_drives(config, ShieldedLearnedACC.of(acc, config, plan.shield), [worst.start], trace=True)
    closest = {"lead": lead, "seed": seed, "trace": again.trace or []}
    return CellDrives(drives=out, closest=closest, closeness=_closeness((lead, worst)))


def _closeness(found: tuple[str, DriveRecord]) -> tuple[bool, float, float]:
    """A drive's rank by how close it came: a collision first, then by time to collision and distance."""
    record = found[1]
    return not record.collided, record.min_ttc, record.min_distance


def learned_accs(grid: Grid, root: Path) -> dict[tuple[str, int], Path]:
    """Every weather and seed's ``best.pt``; FileNotFoundError, in one line, where one is missing."""
    bests = {
        (w, s): acc_dir(root, w, s) / "checkpoints" / "best.pt" for w in grid.weathers for s in grid.seeds
    }
    missing = [str(p) for p in bests.values() if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"no learned ACC at {missing[0]}: run make reproduce first")
    return bests


def campaign(grid: Grid, root: Path, plan: Campaign) -> dict[str, Any]:
    """Every lead × weather: the drives of all seeds pooled, summarised; the collisions per seed."""
    cells = [(w, s) for w in grid.weathers for s in grid.seeds]
    n = len(grid.seeds)
    share = {s: plan.drives // n + (k < plan.drives % n) for k, s in enumerate(grid.seeds)}
    bests = learned_accs(grid, root)
    first = grid.weathers[0]
    results = Parallel(n_jobs=launch.local_jobs(grid.jobs, grid.threads))(
        delayed(campaign_cell)(bests[c], plan, share[c[1]], c[1], grid.threads, c[0] == first) for c in cells
    )
    found_in = dict(zip(cells, results, strict=True))
    by_cell = {cell: found.drives for cell, found in found_in.items()}
    closest = {  # per weather the closest of its cells' closest drives (the first seed's on a tie)
        w: min((f for c, f in found_in.items() if c[0] == w), key=lambda f: f.closeness).closest
        for w in grid.weathers
    }
    for (_, s), found in by_cell.items():  # the classical drives of the first weather stand for all
        for lead in plan.leads:
            found[lead]["classical"] = by_cell[(first, s)][lead]["classical"]
    table: dict[str, Any] = {}
    for lead in plan.leads:
        for weather in grid.weathers:
            row: dict[str, Any] = {}
            for who in ("learned", "classical"):
                drives = {s: by_cell[(weather, s)][lead][who] for s in grid.seeds}
                row[who] = summarise([r for s in grid.seeds for r in drives[s]], plan.shield)
                row[who]["per_seed_collisions"] = {str(s): sum(r.collided for r in drives[s]) for s in drives}
            table[f"{lead}/{weather}"] = row
    perception = {}  # every decision of every lead and seed: the error's tails by true distance
    for w in grid.weathers:
        learned = [r for s in grid.seeds for lead in plan.leads for r in by_cell[(w, s)][lead]["learned"]]
        found = summarise(learned, plan.shield)
        perception[w] = {**found["perception"], "brake_lights": found.get("brake_lights")}
    return {"cells": table, "perception": perception, "stated": stated(bests), "closest": closest,
            "shield": asdict(plan.shield)}  # fmt: skip


def stated(bests: dict[tuple[str, int], Path]) -> dict[str, Any]:
    """Per weather and seed, what its shield's own perception was measured to read (its error bound,
    brake-light threshold and tails on unseen frames); nothing for an ACC whose shield reads its head."""
    out = {}
    for (weather, seed), best in bests.items():
        found = ShieldPerception.beside(best)
        if found is not None:
            keep = ("error", "dark_below", "by_true_distance", "trained")
            out[f"{weather}/{seed}"] = {k: found.record[k] for k in keep if k in found.record}
    return out


def campaign_path(root: Path, seeds: Sequence[int]) -> Path:
    """The record of the campaign of these seeds' ACCs: a grid run with other seeds (``--seeds``) keeps
    its own beside it, so neither is driven again, nor reported, for the other."""
    return root / "safety" / f"campaign-seeds-{'-'.join(map(str, seeds))}.json"


def campaign_key(grid: Grid, root: Path, plan: Campaign) -> str:
    """What the campaign drove: every ACC's checkpoint by content, the leads by content, the drives and
    the shield."""
    leads_ = {name: presets.load_mapping("lead", spec) for name, spec in plan.leads.items()}
    inputs = {}
    for (w, s), best in learned_accs(grid, root).items():
        inputs[f"{w}/{s}"] = runs.file_digest(best)
        if (best.parent / PERCEPTION_FILE).is_file():  # what the shield reads
            inputs[f"{w}/{s}/perception"] = runs.file_digest(best.parent / PERCEPTION_FILE)
    protocol = {
        "duration": DURATION,
        "floor_share": FLOOR_SHARE,
        "speeds": SPEED_SPREAD,
        "margin": START_MARGIN,
    }
    what = {"leads": leads_, "drives": plan.drives, "protocol": protocol, "shield": asdict(plan.shield)}
    return runs.run_key(what, inputs)


def run_campaign(grid: Grid, root: Path, plan: Campaign, force: bool = False) -> dict[str, Any]:
    """The campaign's record under the grid's runs (``safety/campaign-seeds-0-1-2.json`` for seeds 0-2),
    reused while its key holds."""
    path = campaign_path(root, grid.seeds)
    key = campaign_key(grid, root, plan)
    if not force and path.is_file() and json.loads(path.read_text()).get("key") == key:
        return json.loads(path.read_text())
    started = time.perf_counter()
    record = {"key": key, **campaign(grid, root, plan)}
    return machine.write_record(path, runs.finite(record), started)


def target_met(row: dict[str, Any]) -> bool:
    """Issue 41's bar for one lead and weather: no collision in at least 1,000 drives (the 95% upper
    bound at most 0.3%), or, behind a lead where the classical controller itself collides, no more."""
    learned, classical = row["learned"], row["classical"]
    if classical["collisions"]:
        return learned["collisions"] <= classical["collisions"]
    return learned["collisions"] == 0 and learned["collision_rate_upper95"] <= 0.003


def targets(part: dict[str, Any] | None) -> dict[str, Any]:
    """The campaign's row of the targets table (nothing where the grid ran no campaign)."""
    if part is None:
        return {}
    cells = part["cells"]
    return {
        "safety_learned_collisions": {
            k: f"{r['learned']['collisions']}/{r['learned']['drives']}" for k, r in cells.items()
        },
        "safety_no_collision_behind_every_lead": all(part["met"].values()),
    }
