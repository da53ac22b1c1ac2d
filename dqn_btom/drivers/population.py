"""A population of drivers: a distribution over the BToM driver's parameters (``driver=population``).

A car's assistant cannot be retrained for whoever sits in it, so one assistant learns on many drivers.
The population draws a fixed *pool* of drivers from its ranges (by ``seed``); the *held-out* set is a
few anchors chosen to cover the edges — both paper presets, a driver at or below the 1.2 s floor, one
near 7 s, one who wants a shorter gap in the wet — plus the first pool drivers, and training draws
only from the rest of the pool. So no held-out driver is ever met in training, by construction.

The ADAS's observer does not know who drives: it inverts a *nominal* driver (the middle of every range)
and learns only the preferred gap (eq. 1), however the real driver's tolerance, rationality or reaction
time differ from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from dqn_btom import presets
from dqn_btom.drivers.model import DriverConfig, load_driver

# what each drawn parameter must satisfy, as DriverConfig checks it (the population fails before a draw)
_LOWEST = {"preferred_gap": (0.0, False), "tolerance": (0.0, False), "rationality": (0.0, True)}
_LOWEST |= {"reaction_time": (0.0, True)}
DRAWN = ("preferred_gap", "tolerance", "rationality", "reaction_time", "visibility_offset")


@dataclass(frozen=True)
class DriverPopulation:
    """Ranges ``[low, high]`` of the drawn parameters; every other field of a driver comes from ``base``.

    ``visibility_offset`` moves the preferred gap by that many seconds per unit of visibility lost (wet
    sunset loses 0.45: [-0.7, 2.2] is -0.3 to +1.0 s there; negative: closer in the wet).
    ``pool`` drivers are drawn once from ``seed``; ``held_out`` of them (anchors first) are never trained on.
    """

    base: DriverConfig = field(default_factory=lambda: DriverConfig(name="population"))
    preferred_gap: tuple[float, float] = (1.0, 6.5)
    tolerance: tuple[float, float] = (0.4, 0.8)
    rationality: tuple[float, float] = (8.0, 16.0)
    reaction_time: tuple[float, float] = (0.6, 1.2)
    visibility_offset: tuple[float, float] = (-0.7, 2.2)
    pool: int = 200
    held_out: int = 24
    seed: int = 2026

    def __post_init__(self) -> None:
        presets.require_finite(self, "driver.population")
        for key in DRAWN:
            low, high = _range(self, key)
            bound, inclusive = _LOWEST.get(key, (-math.inf, True))
            if low < bound or (low == bound and not inclusive):
                relation = ">=" if inclusive else ">"
                raise ValueError(f"driver.population.{key} must stay {relation} {bound}, got [{low}, {high}]")
        anchors = len(self.anchors())
        if self.pool < 1:
            raise ValueError(f"driver.population.pool must be >= 1, got {self.pool}")
        if not anchors <= self.held_out <= anchors + self.pool - 1:
            raise ValueError(
                f"driver.population.held_out must lie in [{anchors}, {anchors + self.pool - 1}] ({anchors} "
                f"anchors plus pool drivers, leaving at least one to train on), got {self.held_out}"
            )

    # ------------------------------------------------------------------------------ the drivers
    def draw(self, rng: np.random.Generator, name: str) -> DriverConfig:
        """One driver, each drawn parameter uniform in its range."""
        values = {key: float(rng.uniform(*_range(self, key))) for key in DRAWN}
        return replace(self.base, name=name, weather_offsets={}, **values)

    def pool_drivers(self) -> list[DriverConfig]:
        rng = np.random.default_rng(self.seed)
        return [self.draw(rng, f"pool-{i:03d}") for i in range(self.pool)]

    def anchors(self) -> list[DriverConfig]:
        """The held-out drivers at the edges (always held out, whatever the seed)."""
        nominal = self.nominal()
        return [
            load_driver("aggressive"),
            load_driver("conservative"),
            replace(nominal, name="edge-short", preferred_gap=1.0, visibility_offset=0.0),
            replace(nominal, name="edge-long", preferred_gap=6.9, visibility_offset=0.0),
            replace(nominal, name="closer-in-the-wet", preferred_gap=3.0, visibility_offset=-1.5),
        ]

    def held_out_drivers(self) -> list[DriverConfig]:
        anchors = self.anchors()
        return anchors + self.pool_drivers()[: self.held_out - len(anchors)]

    def training_drivers(self) -> list[DriverConfig]:
        return self.pool_drivers()[self.held_out - len(self.anchors()) :]

    def nominal(self) -> DriverConfig:
        """The driver the observer assumes: the middle of every range."""
        middle = {key: round(0.5 * sum(_range(self, key)), 6) for key in DRAWN}
        return replace(self.base, name="nominal", weather_offsets={}, **middle)


def _range(population: DriverPopulation, key: str) -> tuple[float, float]:
    low, high = getattr(population, key)
    if low > high:
        raise ValueError(f"driver.population.{key} is reversed: [{low}, {high}]")
    return low, high


def load_drivers(
    spec: str | Mapping[str, Any] | DriverConfig | DriverPopulation,
) -> DriverConfig | DriverPopulation:
    """A driver or a population from a preset name, a YAML path or a mapping: a ``population`` key makes
    a population whose other keys are its ``base`` driver."""
    if isinstance(spec, (DriverConfig, DriverPopulation)):
        return spec
    mapping = dict(presets.load_mapping("driver", spec)) if isinstance(spec, str) else dict(spec)
    name = mapping.pop("name", spec if isinstance(spec, str) else "custom")
    population = mapping.pop("population", None)
    if population is None:
        return load_driver({"name": name, **mapping})
    if not isinstance(population, Mapping):
        raise TypeError(f"driver.population must be a mapping of ranges, got {type(population).__name__}")
    known = {f.name for f in fields(DriverPopulation)} - {"base"}
    unknown = sorted(set(population) - known)
    if unknown:
        raise ValueError(
            f"driver.population: unknown key(s) {', '.join(unknown)}; valid: {', '.join(sorted(known))}"
        )
    base = load_driver({"name": str(name), **mapping})
    return presets.build(DriverPopulation, {"base": base, **population}, "driver.population")
