"""``dqn-btom-drive``: a person drives in the browser while the assistant learns their gap.

``dqn-btom-drive [overrides]`` composes dqn_btom/conf/drive.yaml (the training config with the ACCA as
its agent, plus ``drive.*``), validates all of it — the assistant's checkpoint included — before it
binds a port or writes a folder, then serves the page on 127.0.0.1 and prints its URL. The session goes
to ``drive.out``/<stamp>/: ``config.yaml``, ``session.jsonl`` (flushed as it goes), and at the end
``summary.json``, ``drive.png`` and, once answered, ``questionnaire.json``.

``dqn-btom-drive --report RUN [RUN ...] [--out DIR]`` writes each session's figure and summary again,
and for several a study's ``study.md`` and ``study.png`` (in DIR, by default the first RUN's parent).
"""

from __future__ import annotations

import difflib
import json
import re
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, fields
from datetime import datetime
from pathlib import Path
from typing import Any

import yaml
from hydra import compose, initialize_config_module
from omegaconf import DictConfig, OmegaConf

from dqn_btom import presets
from dqn_btom.controllers import BeliefGreedyAssistant, FixedGapAssistant
from dqn_btom.dqn import checkpoint
from dqn_btom.drive import report as reports
from dqn_btom.drive.config import DriveConfig
from dqn_btom.drive.server import DriveServer
from dqn_btom.drive.session import DriveSession, Policy
from dqn_btom.envs.acca import ACCAEnv
from dqn_btom.pipeline import config as builder
from dqn_btom.pipeline import runs
from dqn_btom.pipeline.cli import Parser, config_dirs, explained, task_overrides, with_config_dirs
from dqn_btom.pipeline.train import load_agent

PROG = "dqn-btom-drive"


@dataclass
class Prepared:
    """A drive, validated: its settings, the env with its assistant, and the config to record."""

    drive: DriveConfig
    env: ACCAEnv
    act: Policy
    seed: int
    record: dict[str, Any]


def compose_drive(overrides: Sequence[str]) -> DictConfig:
    with initialize_config_module("dqn_btom.conf", version_base="1.3"):
        return compose("drive", overrides=list(overrides), return_hydra_config=True)


def _recorded(path: Path) -> list[str]:
    """The overrides that trained the ACCA checkpoint at ``path`` (its run folder's config.yaml)."""
    if not path.is_file():
        raise ValueError(f"drive.checkpoint {path} not found")
    record = runs.checkpoint_record(path, "drive.checkpoint")
    if (record.get("config") or {}).get("agent", {}).get("name") != "acca":
        raise ValueError(f"drive.checkpoint {path} is not an assistant's (agent=acca) checkpoint")
    return [o for o in record["overrides"] if not o.startswith("hydra.")]


def _assistant(drive: DriveConfig, env: ACCAEnv, plan: builder.Plan) -> Policy:
    c = env.config
    if drive.assistant == "fixed":
        return FixedGapAssistant().act
    if drive.assistant == "belief_greedy":
        return BeliefGreedyAssistant(c.gap_floor, c.gap_max, c.gap_step, can_set=c.set_to == "belief").act
    path = Path(drive.checkpoint)
    checkpoint.load(path, required=("agent",))  # a checkpoint of another kind: one line
    try:
        agent = load_agent(path, plan)
    except RuntimeError:
        raise ValueError(f"drive.checkpoint {path} does not fit the assistant's env of this config") from None
    return lambda obs, _info: agent.act(obs, eval_mode=True)


def prepare(argv: Sequence[str]) -> Prepared:
    """Everything a drive needs, validated; a ValueError (or Hydra's error) in one line otherwise.

    The baseline assistants drive the population grid's env, where the set action goes to the belief's
    suggestion at once (``agent.env.set_to=belief`` unless given); the dqn assistant its own run's."""
    task = with_config_dirs(task_overrides(argv), config_dirs(argv))
    agents = [o.split("=", 1)[1] for o in task if o.startswith("agent=")]
    if agents and agents[-1] != "acca":
        raise ValueError(f"dqn-btom-drive drives the assistant (agent=acca), not agent={agents[-1]}")
    drive = presets.build(
        DriveConfig, OmegaConf.to_container(compose_drive(task).drive, resolve=True), "drive"
    )
    if drive.assistant == "dqn":
        cfg = compose_drive([*_recorded(Path(drive.checkpoint)), *task])
    elif not any(o.startswith("agent.env.set_to=") for o in task):
        cfg = compose_drive(["agent.env.set_to=belief", *task])
    else:
        cfg = compose_drive(task)
    plan = builder.build_plan(cfg, dict(cfg.hydra.runtime.choices))
    env = ACCAEnv(plan.env_config)
    if env.config.set_to == "truth":
        raise ValueError("agent.env.set_to=truth needs the driver's true preference: a person's is unknown")
    act = _assistant(drive, env, plan)
    return Prepared(
        drive, env, act, int(cfg.seed), {"overrides": list(task), "config": builder.resolved(cfg)}
    )


def _explained(error: BaseException, argv: Sequence[str]) -> str:
    """:func:`explained`, and for a ``drive.`` key no session has, the nearest one."""
    match = re.match(r"Could not (?:override|append to config)\W+'?drive\.([\w.]+)", str(error))
    if match:
        keys = [f.name for f in fields(DriveConfig)]
        near = difflib.get_close_matches(match.group(1), keys, n=1)
        hint = f"did you mean drive.{near[0]}?" if near else "valid: " + ", ".join(keys)
        return f"unknown key drive.{match.group(1)}; {hint}"
    return explained(error, argv)


def serve(prepared: Prepared, folder: Path, server: DriveServer) -> DriveSession:
    """Drive the session to its end (or Ctrl-C), then report and wait for the questionnaire."""
    drive = prepared.drive
    session = DriveSession(prepared.env, prepared.act, drive, folder, prepared.seed)
    server.session = session
    threading.Thread(target=server.serve_forever, daemon=True).start()
    print(
        f"{PROG}: drive at {server.url} ({drive.minutes:g} min at speed {drive.speed:g}); session {folder}",
        flush=True,
    )
    stop = threading.Event()
    runner = threading.Thread(target=session.run, args=(stop,), daemon=True)
    runner.start()
    try:
        while runner.is_alive():
            runner.join(0.2)
        summary = reports.report(folder)
        print(
            f"{PROG}: drive over: {summary['interventions']} interventions, settled at "
            f"{summary['settled_gap']:.1f} s; the questionnaire is on the page",
            flush=True,
        )
        if server.answered.wait(drive.linger):
            reports.report(folder)
    except KeyboardInterrupt:
        stop.set()
        runner.join(5.0)
        reports.report(folder)
    finally:
        server.closing.set()
        server.shutdown()
        session.log.close()
    return session


def _report_main(argv: Sequence[str]) -> None:
    parser = Parser(prog=PROG, description="write drive sessions' figures and summaries again")
    parser.add_argument("--report", nargs="+", type=Path, required=True, metavar="RUN")
    parser.add_argument("--out", type=Path, help="where a study of several sessions goes")
    args = parser.parse_args(argv)
    try:
        for folder in args.report:  # every folder checked before any is written
            reports.read_log(folder)
        if len(args.report) == 1:
            print(reports.report(args.report[0]))
        else:
            print(reports.study(args.report, args.out or args.report[0].parent))
    except ValueError as error:
        parser.exit(2, f"{PROG}: error: {error}\n")


def main(argv: Sequence[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--report" in argv:
        _report_main(argv)
        return
    try:
        prepared = prepare(argv)
        drive = prepared.drive
        server = DriveServer(drive.host, drive.port, drive.show_belief)  # a port taken: one line
    except Exception as error:  # noqa: BLE001  (any composition, validation or bind error: one line, exit 2)
        print(f"{PROG}: error: {_explained(error, argv)}", file=sys.stderr)
        raise SystemExit(2) from None
    folder = Path(drive.out) / datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    folder.mkdir(parents=True)
    runs.write_atomic(folder / "config.yaml", yaml.safe_dump(prepared.record, sort_keys=False))
    server.on_answers = lambda answers: runs.write_atomic(
        folder / reports.ANSWERS, json.dumps(answers, indent=2)
    )
    serve(prepared, folder, server)


if __name__ == "__main__":
    main()
