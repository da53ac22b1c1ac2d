"""``dqn-btom-safety`` (``make safety``): the safety campaign of the paper grid's learned ACCs, its page
(``safety.md``) and figure (``safety_closest.png``), from the record
:mod:`dqn_btom.pipeline.paper.campaign` keeps under the grid's runs."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from dqn_btom import presets
from dqn_btom.envs.acc_shield import ShieldConfig
from dqn_btom.pipeline import cli
from dqn_btom.pipeline.cli import one_line
from dqn_btom.pipeline.paper.campaign import (
    DURATION,
    Campaign,
    campaign_path,
    leads,
    run_campaign,
    target_met,
)
from dqn_btom.pipeline.paper.grid import Grid
from dqn_btom.world import load_lead_profile


def _num(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def markdown(result: dict[str, Any]) -> list[str]:
    cells = result["cells"]
    lines = [
        "| lead | weather | drives | learned ACC + shield: collisions (per seed) | 95% upper bound | "
        "closest (m) | min TTC (s) | hardest braking (m/s²) | mean jerk (m/s³) | shield / drive | "
        "classical: collisions | closest (m) | unsafe by the rule / drive | met |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, row in cells.items():
        lead, weather = key.split("/")
        a, c = row["learned"], row["classical"]
        per_seed = " / ".join(str(v) for v in a["per_seed_collisions"].values())
        lines.append(
            f"| {lead} | {weather} | {a['drives']} | {a['collisions']} ({per_seed}) | "
            f"{a['collision_rate_upper95']:.2%} | {_num(a['min_distance'])} | {_num(a['min_ttc'])} | "
            f"{a['hardest_braking']:.2f} | {a['mean_abs_jerk']:.2f} | {a['interventions_per_drive']:.2f} | "
            f"{c['collisions']} | {_num(c['min_distance'])} | {c.get('unsafe_by_bound_per_drive', 0):.2f} | "
            f"{'yes' if target_met(row) else '**no**'} |"
        )
    lines += _stated(result.get("stated") or {})
    lines += [
        "",
        "The distance the shield read against the true one, at every decision of every lead and "
        "seed, by true distance (m; over: perceived minus true, read farther than it is, the side a shield "
        "must bound; under: read nearer; beyond: farther off than the shield assumed at that reading):",
        "",
        "| weather | true distance | decisions | abs p50 | abs p95 | abs p99 | over p99 | over max | "
        "under max | beyond what the shield assumes there |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for weather, found in result["perception"].items():
        for band, p in {"all": found, **found["by_distance"]}.items():
            if p["decisions"]:
                beyond = f"{p['beyond_bound']:.1%}" if "beyond_bound" in p else "—"
                lines.append(
                    f"| {weather} | {band} | {p['decisions']} | {p['abs_p50']:.2f} | {p['abs_p95']:.2f} | "
                    f"{p['abs_p99']:.2f} | {p['over_p99']:.2f} | {p['over_max']:.2f} | {p['under_max']:.2f} "
                    f"| {beyond} |"
                )
    lights = {w: f.get("brake_lights") for w, f in result["perception"].items() if f.get("brake_lights")}
    if lights:
        lines += [
            "",
            "The lead's brake lights as the shield read them, at every decision:",
            "",
            "| weather | decisions behind a braking lead | not seen lit | of those read dark | "
            "behind a lead not braking | seen lit | could not tell (any lead) |",
            "|---|---|---|---|---|---|---|",
        ]
        for weather, b in lights.items():
            dark = b.get("read_dark", "—")
            lines.append(f"| {weather} | {b['braking_decisions']} | {b['missed']} | {dark} | "
                         f"{b['dark_decisions']} | {b['false_alarms']} | {b.get('unsure', 0)} |")  # fmt: skip
    return lines


def _stated(stated: dict[str, Any]) -> list[str]:
    """The table of what each shield assumes: its perception's error bound (m) at each knot and the
    probability below which it reads the lights dark, as measured on unseen frames."""
    if not stated:
        return []
    knots = next(iter(stated.values()))["error"]["knots"]
    lines = [
        "",
        "What each shield assumes: its own perception's error bound (m, by perceived distance) and the "
        "probability below which it reads the lights surely dark, each measured on "
        f"{next(iter(stated.values()))['trained']['config']['test_frames']:,} rendered frames it never "
        "saw (docs/reference/shield.md):",
        "",
        "| weather / seed | " + " | ".join(f"{k:g} m" for k in knots) + " | growth (m/m) | dark below |",
        "|---|" + "---|" * (len(knots) + 2),
    ]
    for key, s in stated.items():
        e = s["error"]
        bounds = " | ".join(f"{b:.2f}" for b in e["bounds"])
        lines.append(f"| {key} | {bounds} | {e['growth']:.2f} | {s['dark_below']:.3f} |")
    return lines


def figure(closest: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(closest), figsize=(6 * len(closest), 6.5), squeeze=False)
    for column, (weather, found) in enumerate(closest.items()):
        t = {k: [row[k] for row in found["trace"]] for k in found["trace"][0]}
        top, bottom = axes[0][column], axes[1][column]
        top.plot(t["time"], t["distance"], color="C0", label="distance")
        top.plot(t["time"], t["perceived"], ":", color="C0", label="as the shield read it")
        bottom.plot(t["time"], t["ego"], color="C0", label="ego speed")
        bottom.plot(t["time"], t["lead"], color="0.4", linewidth=0.8, label="lead speed")
        top.set(ylabel="distance (m)", ylim=(0, None),
                title=f"{weather}: behind {found['lead']}, seed {found['seed']}")  # fmt: skip
        bottom.set(xlabel="time (s)", ylabel="speed (m/s)")
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
    title = "The learned ACC's closest approach in the campaign (its smallest time to collision), shielded"
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def write(record: dict[str, Any], results: Path) -> dict[str, Any]:
    """``safety.md`` and ``safety_closest.png`` from a campaign's record; returns what the summary keeps
    (the record without its traces) and the verdict per lead and weather."""
    results.mkdir(parents=True, exist_ok=True)
    figure(record["closest"], results / "safety_closest.png")
    intro = (
        f"Written by `dqn-btom-safety` ({record['machine']}, {record['wall_time_s'] / 60:.1f} min). "
        f"Drives of {DURATION:.0f} s behind every lead preset, the set gap at the 1.2 s floor half the time, "
        "the starting gap and speed drawn at random, following the lead from its profile's start (only "
        "starts with room to stop behind it braking at its hardest); the learned ACC of every seed through "
        "its shield, as in the ACCA, and the true-state classical controller on the same actions from the "
        "same starts. The bound is the one-sided 95% Clopper-Pearson upper bound on the collision rate."
    )
    page = ["# Safety campaign", "", intro, "", *markdown(record), "", "![closest](safety_closest.png)"]
    (results / "safety.md").write_text("\n".join(page) + "\n")
    kept = {k: v for k, v in record.items() if k != "closest"}
    return {**kept, "met": {k: target_met(r) for k, r in record["cells"].items()}}


def report(root: Path, results: Path, seeds: Sequence[int]) -> dict[str, Any] | None:
    """The campaign's part of a grid's results, from the record of its ``seeds`` under ``root``; without
    one (a grid from before the campaign), none, and no page left over from another grid."""
    path = campaign_path(root, seeds)
    if path.is_file():
        return write(json.loads(path.read_text()), results)
    for name in ("safety.md", "safety_closest.png"):
        (results / name).unlink(missing_ok=True)
    return None


def _pair(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with the value read as YAML (a number, true / false)."""
    key, sep, value = text.partition("=")
    if not sep:
        raise ValueError(f"--shield takes KEY=VALUE, got {text!r}")
    return key, yaml.safe_load(value)


def main(argv: Sequence[str] | None = None) -> None:
    parser = cli.Parser(prog="dqn-btom-safety", description=__doc__.splitlines()[0])
    parser.add_argument("--grid", default="grids/paper.yaml", help="the grid whose learned ACCs drive")
    parser.add_argument("--runs", default="runs/reproduce", help="where the grid's runs are")
    parser.add_argument(
        "--results",
        default="results",
        help="where safety.md and safety_closest.png go (default: the checkout's results/, as make safety)",
    )
    parser.add_argument("--drives", type=int, help="drives per lead and weather (default: the grid's)")
    parser.add_argument("--leads", nargs="+", help="lead names (default: every preset, and --config-dir's)")
    parser.add_argument("--config-dir", action="append", default=[], help="a folder with your own lead/")
    parser.add_argument("--shield", nargs="+", default=[], metavar="KEY=VALUE", help="the shield's keys")
    parser.add_argument("--force", action="store_true", help="drive again though nothing changed")
    args = parser.parse_args(argv)
    try:
        grid = Grid.load(args.grid)
        drives = grid.safety_drives if args.drives is None else args.drives
        found = leads(args.config_dir)
        unknown = sorted(set(args.leads or ()) - set(found))
        if unknown:
            raise ValueError(f"unknown lead {unknown[0]!r}; valid: {', '.join(found)}")
        if drives < len(grid.seeds):
            raise ValueError(f"--drives must be at least the grid's {len(grid.seeds)} seeds, got {drives}")
        specs = {name: found[name] for name in (args.leads or found)}
        for spec in specs.values():
            load_lead_profile(spec)
        shield = presets.build(ShieldConfig, dict(_pair(p) for p in args.shield), "--shield")
        plan = Campaign(specs, drives, shield)
        record = run_campaign(grid, (Path(args.runs) / grid.name).resolve(), plan, args.force)
    except (ValueError, TypeError, FileNotFoundError) as error:
        parser.exit(2, f"dqn-btom-safety: error: {one_line(error)}\n")
    verdict = write(record, Path(args.results))["met"]
    print("\n".join(markdown(record)[: 2 + len(record["cells"])]))
    print(f"\n{sum(verdict.values())} of {len(verdict)} lead x weather cells met; "
          f"{Path(args.results) / 'safety.md'} ({record['wall_time_s'] / 60:.1f} min)")  # fmt: skip


if __name__ == "__main__":
    main()
