"""A population cell as ``cell_job`` writes one: two held-out drivers, each assistant's steady rows the
same for both, one change of driver."""


def _steady(rate: float, per_hour: float, coverage: float = 0.9) -> list[dict]:
    row = {
        "success_rate": rate,
        "interventions_per_hour": per_hour,
        "collision_rate": 0.0,
        "mean_set_gap": 3.0,
        "settle_interventions": 2.0,
        "settle_minutes": 1.0,
        "belief_settle_interventions": 1.0,
        "credible_coverage": coverage,
        "false_alarms": 0,
        "hours": 0.5,
    }
    return [dict(row), dict(row)]


def cell(seed: int, dqn_success: float, coverage: float = 0.9, weather: str = "clear_noon") -> dict:
    """Seed ``seed``'s cell: the DQN's success and credible coverage given, the oracle's 0.8."""
    change = {
        "driver": "a",
        "then": "b",
        "flag_interventions": 1.0,
        "settle_interventions": None,
        "false_alarms_before": 0,
    }
    return {
        "weather": weather,
        "seed": seed,
        "drivers": [{"name": "a", "preferred_here": 1.0}, {"name": "b", "preferred_here": 4.0}],
        "steady": {
            "oracle": _steady(0.8, 10.0),
            "belief_greedy": _steady(0.7, 20.0),
            "dqn_belief": _steady(dqn_success, 15.0, coverage),
            "fixed_1.5": _steady(0.2, 60.0),
            "fixed_2.8": _steady(0.3, 40.0),
        },
        "changes": {"dqn_belief": [change]},
    }
