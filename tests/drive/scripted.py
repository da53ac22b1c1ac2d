"""A scripted person: a preferred gap and a tolerance, read off the gap and act on it by a rule."""

from dataclasses import dataclass


@dataclass(frozen=True)
class ScriptedPerson:
    """Outside ``preferred ± tolerance`` hold the key that brings the gap back; let go once the gap
    crosses to within ``margin`` of ``preferred`` (a person judging by eye)."""

    preferred: float = 2.0
    tolerance: float = 0.5
    margin: float = 0.05

    def decide(self, gap: float | None, held: str | None) -> str | None:
        """The key to press, ``release``, or None (nothing changes)."""
        if gap is None:
            return None
        if held is None and abs(gap - self.preferred) > self.tolerance:
            return "accelerate" if gap > self.preferred else "brake"
        if held == "accelerate" and gap <= self.preferred + self.margin:
            return "release"
        if held == "brake" and gap >= self.preferred - self.margin:
            return "release"
        return None


def interventions_to_settle(lines: list[dict], person: ScriptedPerson) -> int | None:
    """The population grid's measure for a driver whose preference is known: the interventions before
    the decision from which the set gap stays within the person's tolerance of their preferred gap
    (None: it never does)."""
    decisions = [x for x in lines if x["kind"] == "decision"]
    inside = [abs(d["to"] - person.preferred) <= person.tolerance + 1e-9 for d in decisions]
    if not inside or not inside[-1]:
        return None
    first = len(inside) - next(i for i, ok in enumerate(reversed(inside)) if not ok) if not all(inside) else 0
    settled_at = decisions[first]["time"]
    return sum(1 for x in lines if x["kind"] == "intervention" and x["time"] <= settled_at)
