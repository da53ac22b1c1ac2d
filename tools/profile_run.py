"""Where one ``dqn-btom-train`` run spends its time: the run under cProfile, then a line per part
(updates, evaluations, env steps, the learned ACC's decisions inside the ACCA, the final evaluation).

    .venv/bin/python tools/profile_run.py agent=acca experiment=paper threads=1 progress=false \\
        agent.acc_checkpoint=runs/reproduce/paper/acc/clear_noon-seed0/checkpoints/best.pt
"""

from __future__ import annotations

import contextlib
import cProfile
import pstats
import sys
import time

from dqn_btom.pipeline.train import _train_main


def main() -> None:
    sys.argv = ["dqn-btom-train", *sys.argv[1:]]
    profile = cProfile.Profile()
    started = time.perf_counter()
    profile.enable()
    with contextlib.suppress(SystemExit):  # Hydra exits when the run ends
        _train_main()
    profile.disable()
    total = time.perf_counter() - started
    stats = pstats.Stats(profile).stats  # type: ignore[attr-defined]

    def cumulative(path_end: str, function: str) -> float:
        return sum(
            v[3] for (path, _, name), v in stats.items() if path.endswith(path_end) and name == function
        )

    run = cumulative("dqn/trainer.py", "run")
    updates = cumulative("dqn/agent.py", "update")
    evaluations = cumulative("dqn/trainer.py", "_evaluate")
    steps = cumulative("envs/acc.py", "step") + cumulative("envs/acca.py", "step")
    learned_acc = cumulative("envs/acc_policies.py", "acceleration")
    print(f"total {total:.1f} s")
    print(f"  updates {updates:.1f} s, evaluations during training {evaluations:.1f} s")
    print(f"  env steps {steps:.1f} s (evaluation included); the learned ACC's decisions {learned_acc:.1f} s")
    print(f"  the final evaluation {cumulative('pipeline/train.py', '_evaluate'):.1f} s")
    print(f"  the rest of the loop (acting, replay sampling, logging) {run - updates - evaluations:.1f} s")


if __name__ == "__main__":
    main()
