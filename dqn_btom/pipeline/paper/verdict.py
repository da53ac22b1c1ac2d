"""A reproduction set against the published ones: for every quantity the report claims (a target's
cell, :mod:`.claims`), whether this machine's 95% interval over seeds and the published one overlap, and
one line for the lot, with the CPU of each side. The published results are the claims of a committed
reproduction, one file per grid, CPU type and set of seeds
(``results/published/<grid>-<cpu>-seeds-0-1-2.json``, written by ``dqn-btom-reproduce --publish`` or
``dqn-btom-population --publish``), so a user whose run misses a bar can tell their machine's draw from
the package's fault.
"""

from __future__ import annotations

import argparse
import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dqn_btom.pipeline import runs
from dqn_btom.pipeline.intervals import Interval

PUBLISHED = Path("results/published")


def cpu_type(machine: str) -> str:
    """A file name for a machine's CPU type: its model, architecture and vector units, the cores and
    Python left out ("AMD EPYC, x86_64, AVX2, 2 cores, Python 3.11.7" -> "amd-epyc-x86_64-avx2")."""
    parts = [p for p in machine.split(", ") if not p.endswith(" cores") and not p.startswith("Python ")]
    return re.sub(r"[^a-z0-9_]+", "-", " ".join(parts).lower()).strip("-") or "unknown"


def published_name(grid: str, machine: str, seeds: Sequence[int]) -> str:
    """The file a reproduction is published as: its grid, CPU type and seeds (the three-seed and the
    ten-seed runs of one grid and CPU type are kept side by side, and each grid's beside the other's)."""
    return f"{grid}-{cpu_type(machine)}-seeds-{'-'.join(map(str, seeds))}.json"


def publish(summary: dict[str, Any], folder: Path = PUBLISHED) -> Path:
    """Keep ``summary``'s claims as the published results of its CPU type and seeds; returns the file."""
    if not summary.get("claims"):
        raise ValueError("the summary has no claims to publish: write it with this version's report first")
    if not summary.get("machine") or not _seeds(summary) or not _grid(summary):
        raise ValueError("the summary names no machine, grid or seeds: write it with this version's report")
    record = {k: summary.get(k) for k in ("machine", "cpu", "numerics", "finished_at", "wall_time_s")}
    record |= {"grid": _grid(summary), "seeds": _seeds(summary), "claims": summary["claims"]}
    path = folder / published_name(_grid(summary), summary["machine"], _seeds(summary))
    runs.write_atomic(path, json.dumps(runs.finite(record), indent=1) + "\n")
    return path


def publish_file(summary_path: Path, folder: Path = PUBLISHED) -> Path:
    """:func:`publish` of a written ``summary.json``; ValueError in one line where there is none."""
    try:
        summary = json.loads(summary_path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{summary_path} is missing: reproduce first") from None
    except ValueError as error:  # not JSON
        raise ValueError(f"{summary_path} is not a summary: {error}") from None
    if not isinstance(summary, dict):
        raise ValueError(f"{summary_path} is not a summary: no mapping at its top")
    return publish(summary, folder)


def _key(claim: dict[str, Any]) -> tuple[str, str]:
    return claim["target"], claim["cell"]


def compare(summary: dict[str, Any], published: dict[str, Any]) -> dict[str, Any]:
    """Per quantity both claim: the two intervals and whether they overlap (a side without an interval
    — a seed that collided, a single seed — does not agree)."""
    theirs = {_key(c): c for c in published.get("claims", [])}
    rows, undefined = [], 0
    for claim in summary.get("claims", []):
        if _key(claim) not in theirs:
            continue
        yours, ref = Interval.from_dict(claim), Interval.from_dict(theirs[_key(claim)])
        undefined += not (yours.defined and ref.defined)
        rows.append(
            {"target": claim["target"], "cell": claim["cell"], "yours": str(yours), "published": str(ref),
             "agree": yours.overlaps(ref)}
        )  # fmt: skip
    same = (published.get("machine"), published.get("finished_at")) == (
        summary.get("machine"),
        summary.get("finished_at"),
    )
    return {
        "published": published.get("machine"),
        "published_at": published.get("finished_at"),
        "published_seeds": published.get("seeds"),
        "this_run": same,
        "same_numerics": same_numerics(summary, published),
        "agree": sum(r["agree"] for r in rows),
        "of": len(rows),
        "without_interval": undefined,  # of the disagreeing: one side has no interval to compare
        "rows": rows,
    }


def same_numerics(summary: dict[str, Any], published: dict[str, Any]) -> bool | None:
    """Whether the two machines' numerics hashes agree (None where either record has none): only then can
    a seed give the same runs on both (dqn_btom/pipeline/fingerprint.py)."""
    ours, theirs = summary.get("numerics"), published.get("numerics")
    return None if not ours or not theirs else ours == theirs


def _grid(summary: dict[str, Any]) -> Any:
    grid = summary.get("grid")
    return grid.get("name") if isinstance(grid, dict) else grid


def _seeds(summary: dict[str, Any]) -> list[int] | None:
    grid = summary.get("grid")
    return grid.get("seeds") if isinstance(grid, dict) else None


def load_published(folder: Path | None) -> list[dict[str, Any]]:
    """Every published file in ``folder`` (none: no folder); ValueError in one line naming a file that
    is not a published record. A reproduction reads them before any work, not after an hour of it."""
    if folder is None or not folder.is_dir():
        return []
    out = []
    for path in sorted(folder.glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except ValueError as error:
            raise ValueError(f"published results {path} are not JSON: {error}") from None
        if not isinstance(record, dict) or not isinstance(record.get("claims"), list):
            raise ValueError(f"published results {path} hold no list of claims (write them with --publish)")
        out.append(record)
    return out


def verdicts(summary: dict[str, Any], folder: Path | None) -> list[dict[str, Any]]:
    """:func:`compare` against every file in ``folder`` published for the same grid (none: nothing to
    compare; the quick grid's numbers mean nothing against the paper grid's)."""
    return [compare(summary, p) for p in load_published(folder) if p.get("grid") == _grid(summary)]


def seed_count(verdict: dict[str, Any]) -> str:
    """The published run's seed count as the verdict line writes it (", 10 seeds"; "" where it named none)."""
    seeds = verdict.get("published_seeds")
    return f", {len(seeds)} seeds" if seeds else ""


def line(verdict: dict[str, Any], machine: str | None) -> str:
    """The one line a reproduction ends with."""
    note = "; the published run is this one" if verdict["this_run"] else ""
    numerics = verdict.get("same_numerics")
    if numerics is not None and not verdict["this_run"]:
        note += "; the same numerics: a seed's runs should match" if numerics else "; other numerics"
    count = seed_count(verdict)
    undefined = verdict.get("without_interval", 0)
    apart = f", {undefined} of the rest without an interval on one side" if undefined else ""
    return (
        f"Your reproduction agrees with the published results on {verdict['agree']} of {verdict['of']} "
        f"quantities (95% intervals over seeds overlap{apart}; yours: {machine}; "
        f"published: {verdict['published']}, "
        f"{verdict['published_at']}{count}{note})"
    )


def lines(summary: dict[str, Any], folder: Path | None) -> list[str]:
    """What a reproduction prints at its end: one :func:`line` per published file, or that there was none."""
    found = summary.get("verdict", [])
    if not found:
        where = f"no published results of grid {_grid(summary)} in {folder}/ to compare with"
        return [] if folder is None else [where]
    return [line(v, summary.get("machine")) for v in found]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``--published`` and ``--publish``, as every grid's command takes them."""
    parser.add_argument("--published", default=str(PUBLISHED), help="the published results to compare with")
    parser.add_argument(
        "--publish",
        action="store_true",
        help="keep the results folder's claims as the published results of this CPU type, and stop",
    )


def publish_from(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """``--publish``: ``args.results``' claims published, the file named; or one line and exit 2."""
    try:
        path = publish_file(Path(args.results) / "summary.json", Path(args.published))
    except ValueError as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    print(f"published the claims of {args.results}/summary.json as {path}")
