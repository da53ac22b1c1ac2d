"""Compare two reproductions of the same grid (e.g. float32 against bfloat16) from their summary.json:
the learned ACC's set-gap error per weather and every DQN assistant's success, mean ± std over seeds,
with whether the difference lies within the seed spread. Prints a markdown table.

    python tools/compare_grids.py results/summary.json results-bf16/summary.json --names float32 bfloat16
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

TOLERANCE = 0.02  # where both seed spreads are ~0, a difference this small is still "the same"


def rows(summary: dict) -> dict[str, tuple[float, float]]:
    """(mean, std over seeds) of each compared quantity, by a readable name."""
    out = {}
    by_weather: dict[str, list[list[float]]] = {}
    for row in summary["acc_tracking"]:
        by_weather.setdefault(row["weather"], []).append(row["error_per_seed"])
    for weather, per_gap in by_weather.items():
        per_seed = np.mean(np.array(per_gap), axis=0)  # each seed's mean error over the set gaps
        out[f"ACC set-gap error (s), {weather}"] = (float(per_seed.mean()), float(per_seed.std()))
    for row in summary["ablations"]:
        if row["assistant"].startswith("dqn"):
            name = f"ACCA success, {row['assistant']}, {row['driver']}, {row['weather']}, {row['acc']} ACC"
            out[name] = (row["success_rate"], row["success_rate_std"])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    parser.add_argument("--names", nargs=2, default=["first", "second"])
    args = parser.parse_args()
    first, second = (json.loads(p.read_text()) for p in (args.first, args.second))
    a, b = rows(first), rows(second)
    print(f"| quantity | {args.names[0]} | {args.names[1]} | within the seed spread |")
    print("|---|---|---|---|")
    within = 0
    for name in a:
        (ma, sa), (mb, sb) = a[name], b[name]
        ok = abs(ma - mb) <= max(sa, sb, TOLERANCE)
        within += ok
        print(f"| {name} | {ma:.3f} ± {sa:.3f} | {mb:.3f} ± {sb:.3f} | {'yes' if ok else '**no**'} |")
    wall = [s["wall_time_s"] / 60 for s in (first, second)]
    print(f"| wall time (min) | {wall[0]:.1f} | {wall[1]:.1f} | |")
    print(f"\n{within} of {len(a)} within the seed spread (|difference| ≤ the larger std, or ≤ {TOLERANCE}).")


if __name__ == "__main__":
    main()
