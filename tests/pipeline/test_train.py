"""End-to-end runs of dqn-btom-train / dqn-btom-eval through Hydra, in subprocesses (quick preset)."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from dqn_btom import presets
from dqn_btom.dqn import checkpoint
from dqn_btom.drivers import load_driver
from dqn_btom.envs.acca import ACCAEnv
from dqn_btom.envs.shield_perception import PERCEPTION_FILE, ShieldPerception
from dqn_btom.pipeline import runs
from dqn_btom.pipeline.cli import task_overrides
from dqn_btom.pipeline.paper.figures import scalars

QUICK = ["experiment=quick", "progress=false", "threads=1"]


def run(cwd: Path, *args: str, entry: str = "main", check: bool = True) -> subprocess.CompletedProcess:
    """Run dqn-btom-train (``main``) or dqn-btom-eval (``eval_main``) as a user would, in ``cwd``."""
    command = [sys.executable, "-c", f"from dqn_btom.pipeline.train import {entry}; {entry}()", *args]
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=600)
    if check:
        assert result.returncode == 0, result.stderr[-2000:]
    return result


def only_run_dir(tmp_path: Path, agent: str) -> Path:
    (path,) = (tmp_path / "runs" / agent / "quick").iterdir()
    return path


def test_an_acc_run_writes_config_tensorboard_checkpoints_and_metrics(tmp_path):
    result = run(tmp_path, "agent=acc", *QUICK)
    run_dir = only_run_dir(tmp_path, "acc")
    # its line as it ends: the folder, the wall time and both evaluations, each named (issue 43)
    assert f"run runs/acc/quick/{run_dir.name} finished in " in result.stdout
    metrics = json.loads((run_dir / "metrics.json").read_text())
    collided = sum(r["collision"] for r in metrics["tracking"]["rows"])
    assert (
        f"greedy episodes: collisions {metrics['collision_rate']:.0%}; set-gap tracking: error "
        f"{metrics['tracking']['mean_error']:.2f} s, {collided} of 6 set gaps collided"
    ) in result.stdout
    assert {"config.yaml", "tensorboard", "checkpoints", "metrics.json"} <= {
        p.name for p in run_dir.iterdir()
    }
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert {"mean_return", "collision_rate", "rms_gap_error", "time_in_green", "time_in_red"} <= set(metrics)
    assert sum(metrics[f"time_in_{z}"] for z in ("red", "yellow", "green", "free")) == pytest.approx(1.0)
    events = EventAccumulator(str(run_dir / "tensorboard"), size_guidance={"images": 0})
    events.Reload()
    assert {"losses/td_loss", "charts/episodic_return", "charts/epsilon", "charts/SPS"} <= set(
        events.Tags()["scalars"]
    )
    assert "camera/frame" in events.Tags()["images"]


def test_an_acca_run_names_its_acc_and_logs_the_assistants_charts(tmp_path):
    run(tmp_path, "agent=acca", "driver=aggressive", *QUICK)
    run_dir = only_run_dir(tmp_path, "acca")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    table1 = {"success_rate", "mean_gap_success", "fail_rate", "mean_gap_failure", "gap_difference"}
    assert table1 | {"interventions_per_minute"} <= set(metrics)
    assert metrics["success_rate"] + metrics["fail_rate"] == pytest.approx(1.0)
    keys = set(EventAccumulator(str(run_dir / "tensorboard")).Reload().Tags()["scalars"])
    assert {"charts/success_rate", "charts/set_gap", "charts/interventions"} <= keys
    # the trained ACC of another run drives this one, and dqn-btom-eval re-runs it in another weather
    (tmp_path / "acc").mkdir()
    run(tmp_path / "acc", "agent=acc", *QUICK)
    acc_ckpt = only_run_dir(tmp_path / "acc", "acc") / "checkpoints" / "last.pt"
    run(tmp_path / "acc", "agent=acca", f"agent.acc_checkpoint={acc_ckpt}", *QUICK)
    evaluated = run(
        tmp_path,
        f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}",
        "episodes=2",
        "weather=wet_sunset",
        entry="eval_main",
    )
    result = json.loads(evaluated.stdout)
    assert result["episodes"] == 2 and result["overrides"] == ["weather=wet_sunset"]
    assert Path(result["out"], "metrics.json").is_file()


def test_an_acc_run_trains_its_shields_perception_and_the_acca_drives_through_it(tmp_path):
    run(tmp_path, "agent=acc", *QUICK)
    checkpoints = only_run_dir(tmp_path, "acc") / "checkpoints"
    record = ShieldPerception.load(checkpoints / PERCEPTION_FILE).record
    assert record["trained"]["config"]["frames"] == 300  # experiment=quick's
    metrics = json.loads((checkpoints.parent / "metrics.json").read_text())
    assert "tracking_shielded" in metrics and "lead_safety_shielded" in metrics
    best = checkpoints / "best.pt"
    run(tmp_path, "agent=acca", f"agent.acc_checkpoint={best}", *QUICK)
    inputs = yaml.safe_load((only_run_dir(tmp_path, "acca") / "config.yaml").read_text())["inputs"]
    assert inputs["acc_perception_sha256"] == runs.file_digest(checkpoints / PERCEPTION_FILE)
    (tmp_path / "none").mkdir()
    run(tmp_path / "none", "agent=acc", "experiment.perception_frames=0", *QUICK)
    assert not (only_run_dir(tmp_path / "none", "acc") / "checkpoints" / PERCEPTION_FILE).exists()


def test_the_same_command_twice_gives_identical_metrics(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    first.mkdir()
    second.mkdir()
    run(first, "agent=acca", "seed=3", *QUICK)
    run(second, "agent=acca", "seed=3", *QUICK)
    assert (only_run_dir(first, "acca") / "metrics.json").read_text() == (
        only_run_dir(second, "acca") / "metrics.json"
    ).read_text()


def test_reuse_keeps_a_finished_run_and_retrains_when_the_config_changed(tmp_path):
    run_dir = tmp_path / "run"
    args = ["agent=acc", "experiment=quick", "progress=false", "reuse=true", f"hydra.run.dir={run_dir}"]
    run(tmp_path, *args, "threads=1")
    metrics = run_dir / "metrics.json"
    first, stamp = metrics.read_text(), metrics.stat().st_mtime_ns
    episodes = len(scalars(run_dir, "charts/episodic_return"))
    again = run(tmp_path, *args, "threads=2")  # threads change how, not what, it computes
    assert "reused" in again.stdout and metrics.stat().st_mtime_ns == stamp
    changed = run(tmp_path, *args, "threads=1", "seed=1")
    assert "reused" not in changed.stdout and metrics.read_text() != first
    assert len(scalars(run_dir, "charts/episodic_return")) == episodes  # the old curves were cleared
    assert "other numerics" not in again.stdout  # trained on this machine


def test_a_run_reused_from_a_machine_with_other_numerics_says_so_and_is_kept(tmp_path):
    from dqn_btom.pipeline.machine import trained_on

    run_dir = tmp_path / "run"
    args = [
        "agent=acc",
        "experiment=quick",
        "progress=false",
        "reuse=true",
        "threads=1",
        f"hydra.run.dir={run_dir}",
    ]
    run(tmp_path, *args)
    saved = yaml.safe_load((run_dir / "config.yaml").read_text())
    assert saved["trained_on"] == trained_on()
    saved["trained_on"] = {
        "machine": "Other CPU, x86_64, AVX2",
        "cpu": "family 25",
        "numerics": {"render": "0"},
    }
    (run_dir / "config.yaml").write_text(yaml.safe_dump(saved, sort_keys=False))
    metrics = (run_dir / "metrics.json").read_text()
    again = run(tmp_path, *args)
    lines = again.stdout.splitlines()
    reused = next(k for k, line in enumerate(lines) if line.endswith(" reused"))
    assert "trained on other numerics (Other CPU, x86_64, AVX2; family 25)" in lines[reused + 1]
    assert (run_dir / "metrics.json").read_text() == metrics  # told, not retrained


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["weather=monsoon"], "Could not find 'weather/monsoon' Available options in 'weather': clear_night"),
        (
            ["agent.dqn.gama=0.9"],
            "unknown key agent.dqn.gama in agent=acc's config; did you mean agent.dqn.gamma?",
        ),
        (["agent.dqn.gamma=abc"], "could not be converted to Float"),
        (["agent.dqn.gamma=1.5"], "dqn.gamma must lie in [0, 1]"),
        (["driver.tolerance=0"], "tolerance must be > 0"),
        (["agent=acca", "agent.env.gap_floor=0.5"], "inside the red zone"),
        (["agent.dqn.learning_rate=nan"], "agent.dqn.learning_rate must be a finite number, got nan"),
        (["agent=acc", "+agent.env.set_gap=nan"], "agent.env.set_gap must be a finite number, got nan"),
        (["agent=acc", "agent.env.set_gap=inf"], "agent.env.set_gap must be a finite number, got inf"),
        (["agent=acca", "driver.preferred_gap=nan"], "driver.preferred_gap must be a finite number, got nan"),
        (
            ["agent=acc", "agent.env.reward.green=-inf"],
            "agent.env.reward.green must be a finite number, got -inf",
        ),
        (
            ["agent=acc", "agent.env.gap_floor=1.3"],
            "agent.env.gap_floor applies to agent=acca, not to agent=acc",
        ),
        (
            ["agent=acc", "agent.use_belief=true"],
            "agent.use_belief applies to agent=acca only, not to agent=acc",
        ),
        (["agent=acca", "agent.env.driver.preferred_gap=3"], "agent.env.driver is set by the driver group"),
        (["seed=-1"], "seed must be an integer in [0, 2147483648), got -1"),
        (["seed=2147483648"], "seed must be an integer in [0, 2147483648), got 2147483648"),
    ],
)
def test_bad_config_fails_in_one_line_and_writes_nothing(tmp_path, args, message):
    result = run(tmp_path, *args, *QUICK, check=False)
    assert result.returncode == 2
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_hydras_own_flags_and_their_values_are_not_taken_for_overrides(tmp_path):
    argv = ["--cfg", "job", "-m", "seed=1", "--info", "defaults", "-cn", "config", "--info", "weather=fog"]
    assert task_overrides(argv) == ["seed=1", "weather=fog"]  # a bare --info takes no topic
    result = run(tmp_path, "--cfg", "job", "seed=3", *QUICK)
    assert "seed: 3" in result.stdout and list(tmp_path.iterdir()) == []  # printed, nothing trained


def test_a_user_adds_a_driver_and_a_weather_from_their_own_folder(tmp_path, monkeypatch):
    conf = tmp_path / "my_conf"
    (conf / "driver").mkdir(parents=True)
    (conf / "weather").mkdir()
    (conf / "driver" / "cautious.yaml").write_text("preferred_gap: 3.3\ntolerance: 0.4\n")
    dusk = "defaults:\n  - clear_noon  # the package's option, extended\n  - _self_\n"
    dusk += "illumination: 0.5\nvisibility: 0.7\n"
    (conf / "weather" / "dusk.yaml").write_text(dusk)
    args = ["--config-dir", str(conf), "agent=acca", "driver=cautious", "weather=dusk", *QUICK]
    run(tmp_path, *args, "experiment.episodes=2")
    record = yaml.safe_load((only_run_dir(tmp_path, "acca") / "config.yaml").read_text())
    assert record["choices"]["driver"] == "cautious" and record["choices"]["weather"] == "dusk"
    assert (
        record["config"]["driver"]["preferred_gap"] == 3.3
        and record["config"]["weather"]["visibility"] == 0.7
    )
    missing = run(tmp_path, "agent=acca", "driver=cautious", *QUICK, check=False)  # without the folder
    assert missing.returncode == 2 and "Could not find 'driver/cautious'" in missing.stderr
    # dqn-btom-eval finds the same folder the same way (issue 43), and keeps its path out of folder names
    ckpt = f"checkpoint={only_run_dir(tmp_path, 'acca') / 'checkpoints' / 'last.pt'}"
    refused = run(tmp_path, ckpt, "episodes=2", entry="eval_main", check=False)
    assert refused.returncode == 2 and "Could not find 'driver/cautious'" in refused.stderr
    evaluated = run(tmp_path, "--config-dir", str(conf), ckpt, "episodes=2", entry="eval_main")
    result = json.loads(evaluated.stdout)
    assert Path(result["out"]).name == "eval-episodes=2" and result["episodes"] == 2
    # and from Python, the same folder and names (issue 43)
    monkeypatch.setattr(presets, "_USER_DIRS", [])
    presets.add_config_dir(conf)
    env = ACCAEnv({"driver": "cautious", "acc": {"world": {"weather": "dusk"}}, "max_steps": 1})
    assert env.driver.preferred_gap == 3.3 and env.world.weather.visibility == 0.7


def test_two_evaluations_that_differ_in_any_override_land_in_two_folders(tmp_path):
    run(tmp_path, "agent=acc", *QUICK)
    ckpt = f"checkpoint={only_run_dir(tmp_path, 'acc') / 'checkpoints' / 'last.pt'}"
    outs = [
        json.loads(run(tmp_path, ckpt, *args, entry="eval_main").stdout)
        for args in (["episodes=1"], ["episodes=2"], ["episodes=1", "seed=5"])
    ]
    assert len({o["out"] for o in outs}) == 3 and [o["episodes"] for o in outs] == [1, 2, 1]
    written = [json.loads(Path(o["out"], "metrics.json").read_text()) for o in outs]
    assert [w["episodes"] for w in written] == [1, 2, 1]


@pytest.mark.parametrize(
    ("flags", "printed"),
    [
        (["--cfg", "hydra"], "hydra:\n  run:"),
        (["--cfg", "all"], "agent:\n  name: acca"),
        (["experiment.episodes=7", "--cfg", "job", "--resolve"], "episodes: 7"),
        (["--cfg", "job", "--package", "driver"], "# @package driver\npreferred_gap: 0.9"),
        (["--info", "defaults"], "Defaults List"),
        (["--help"], "== Configuration groups =="),
        (["--help"], "dqn-btom-train: train the learned ACC"),
        (["-cn", "config", "--cfg", "job"], "name: acca"),
    ],
)
def test_hydras_flags_behave_as_in_any_hydra_app_and_train_nothing(tmp_path, flags, printed):
    result = run(tmp_path, "agent=acca", "driver=aggressive", *flags)
    assert printed in result.stdout and list(tmp_path.iterdir()) == []


def test_two_hydra_modes_at_once_fail_in_one_line(tmp_path):
    result = run(tmp_path, "-m", "seed=0,1", "--cfg", "job", check=False)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "only one of --run, --multirun, --cfg" in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_a_multirun_sweep_names_each_run_by_its_overrides(tmp_path, launcher):
    extra = ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"] if launcher == "joblib" else []
    run(
        tmp_path,
        "-m",
        "agent=acca",
        "driver=aggressive,conservative",
        "weather=clear_noon,wet_sunset",
        "seed=0,1",
        *QUICK,
        *extra,
    )
    (sweep,) = (tmp_path / "runs" / "multirun").iterdir()
    runs = sorted(p.name for p in sweep.iterdir() if p.is_dir())
    assert len(runs) == 8
    assert "agent=acca,driver=aggressive,experiment=quick,seed=0,weather=clear_noon" in runs
    for name in runs:  # each run trained what its name says, and evaluated it
        asked = dict(pair.split("=") for pair in name.split(","))
        record = yaml.safe_load((sweep / name / "config.yaml").read_text())
        assert record["choices"]["driver"] == asked["driver"]
        assert record["choices"]["weather"] == asked["weather"]
        assert record["config"]["driver"]["preferred_gap"] == load_driver(asked["driver"]).preferred_gap
        assert record["config"]["seed"] == int(asked["seed"])
        metrics = json.loads((sweep / name / "metrics.json").read_text())
        assert metrics["success_rate"] + metrics["fail_rate"] == pytest.approx(1.0)


# Runs dqn-btom-train and SIGKILLs it right after it wrote the first last.pt past step 60: the same point
# on every machine, however fast (no polling race, no deadline).
KILLED_AFTER_A_CHECKPOINT = """
import os, signal, sys
from dqn_btom import presets
from dqn_btom.dqn import checkpoint
from dqn_btom.envs.acca import ACCAEnv
from dqn_btom.envs.shield_perception import PERCEPTION_FILE, ShieldPerception
save = checkpoint.save
def save_then_die(path, payload):
    save(path, payload)
    if str(path).endswith("last.pt") and int(payload["global_step"]) >= 60:
        os.kill(os.getpid(), signal.SIGKILL)
checkpoint.save = save_then_die
from dqn_btom.pipeline.train import main
main()
"""


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_last_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    args = [
        "agent=acca",
        "experiment=quick",
        "experiment.episodes=60",
        "experiment.checkpoint_interval=12",
        "progress=false",
        "threads=1",
        f"hydra.run.dir={run_dir}",
    ]
    killed = subprocess.run(
        [sys.executable, "-c", KILLED_AFTER_A_CHECKPOINT, *args],
        cwd=tmp_path,
        capture_output=True,
        timeout=600,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert not (run_dir / "metrics.json").exists()
    written = int(checkpoint.load(run_dir / "checkpoints" / "last.pt")["global_step"])
    assert 60 <= written < 60 * 6  # killed part-way
    run(tmp_path, *args, "resume=true")
    summary = json.loads((run_dir / "train_summary.json").read_text())
    assert summary["global_step"] == 60 * 6 and summary["episodes"] == 60
    assert json.loads((run_dir / "metrics.json").read_text())["episodes"] == 2
    episodes = scalars(run_dir, "charts/episodic_length")
    assert [step for step, _ in episodes] == [6 * (k + 1) for k in range(60)]  # continuous, no gap, no repeat
