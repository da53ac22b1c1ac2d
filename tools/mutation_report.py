"""Summarise a finished ``mutmut run`` (``make mutation``): the score per module, then every surviving
mutant with its diff, as Markdown on stdout. Run from the repository root after ``mutmut run``."""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter, defaultdict

MUTMUT = [sys.executable, "-m", "mutmut"]
STATUS = re.compile(r"^\s*(?P<name>\S+): (?P<status>.+)$")


def statuses() -> dict[str, str]:
    """Mutant name -> status ('killed', 'survived', 'timeout', ...) for every mutant of the last run."""
    out = subprocess.run([*MUTMUT, "results", "--all", "true"], capture_output=True, text=True, check=True)
    return {m["name"]: m["status"].strip() for m in map(STATUS.match, out.stdout.splitlines()) if m}


def module_of(name: str) -> str:
    """``dqn_btom.dqn.agent.xǁDQNAgentǁupdate__mutmut_3`` -> ``dqn_btom/dqn/agent.py``."""
    return name.split(".x")[0].replace(".", "/") + ".py"


def row(label: str, counts: Counter) -> str:
    n, killed = sum(counts.values()), counts["killed"] + counts["timeout"]
    return f"| {label} | {n} | {counts['killed']} | {counts['timeout']} | {n - killed} | {killed / n:.1%} |"


def main() -> None:
    by_module: dict[str, Counter] = defaultdict(Counter)
    survivors: dict[str, list[str]] = defaultdict(list)
    for name, status in statuses().items():
        by_module[module_of(name)][status] += 1
        if status not in ("killed", "timeout"):
            survivors[module_of(name)].append(name)
    print("| module | mutants | killed | timeout | survived or not run | score |")
    print("|---|---:|---:|---:|---:|---:|")
    for module, counts in sorted(by_module.items()):
        print(row(f"`{module}`", counts))
    print(row("all", sum(by_module.values(), Counter())))
    for module, names in sorted(survivors.items()):
        print(f"\n## {module}\n")
        for name in names:
            diff = subprocess.run([*MUTMUT, "show", name], capture_output=True, text=True).stdout
            changed = [line for line in diff.splitlines() if line[:1] in "+-" and line[:3] not in "+++---"]
            print(f"- `{name.split('.x', 1)[1]}`: " + " → ".join(f"`{line[1:].strip()}`" for line in changed))


if __name__ == "__main__":
    main()
