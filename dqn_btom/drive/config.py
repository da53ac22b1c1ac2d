"""The ``drive`` keys of ``dqn-btom-drive`` (``drive.KEY=VALUE``), typed for Hydra from one dataclass.

Every other key is the package's own (``weather=``, ``lead=``, ``agent.acc_checkpoint=``, ``agent.env.*``
of the ACCA): the drive composes ``dqn_btom/conf/drive.yaml``, the training config with the ACCA as its
agent, so what a person drives is what ``dqn-btom-train agent=acca`` would build.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore

from dqn_btom import presets
from dqn_btom.drivers.person import PersonConfig
from dqn_btom.pipeline.schema import RootSchema, _twin

ASSISTANTS = ("belief_greedy", "fixed", "dqn")  # dqn: a trained ACCA checkpoint (drive.checkpoint)


@dataclass(frozen=True)
class DriveConfig:
    """One session: who assists, how long and how fast it runs, where it is served and recorded."""

    assistant: str = "belief_greedy"
    checkpoint: str | None = None  # the dqn assistant's best.pt, in its run folder (config.yaml beside)
    minutes: float = 10.0  # of driving, in the world's time
    speed: float = 1.0  # world seconds per wall-clock second (tests drive faster)
    host: str = "127.0.0.1"
    port: int = 0  # 0: a free port
    out: str = "runs/drive"  # sessions go to OUT/<stamp>/
    view_height: int = 288  # the page's dashcam: the agent's lens, larger (the agent sees its own)
    view_width: int = 512
    fps: float = 20.0  # frames a wall-clock second: the physics rate (dt = 0.05 s) at speed 1
    show_belief: bool = True  # the researcher's view: the belief's mean and 90% interval on the page
    wait_for_page: bool = True  # the drive starts when the page opens (false: at once)
    linger: float = 900.0  # s the server waits after the drive for the questionnaire
    brake: float = PersonConfig.brake  # m/s² while the person holds brake (the ego's limits clip it)
    accelerate: float = PersonConfig.accelerate  # m/s² while they hold accelerate

    def __post_init__(self) -> None:
        presets.require_finite(self, "drive")
        if self.assistant not in ASSISTANTS:
            raise ValueError(
                f"drive.assistant must be one of {', '.join(ASSISTANTS)}, got {self.assistant!r}"
            )
        if (self.assistant == "dqn") != (self.checkpoint is not None):
            raise ValueError("drive.checkpoint=PATH goes with drive.assistant=dqn, and only with it")
        if self.minutes <= 0 or self.speed <= 0 or self.fps <= 0 or self.linger < 0:
            raise ValueError("drive.minutes, drive.speed and drive.fps must be positive, drive.linger >= 0")
        if not 0 <= self.port <= 65535:
            raise ValueError(f"drive.port must lie in [0, 65535], got {self.port}")
        if not (16 <= self.view_height <= 2160 and 16 <= self.view_width <= 3840):
            raise ValueError("drive.view_height and view_width must lie in 16..2160 and 16..3840 pixels")
        _ = self.person  # brake and accelerate: checked by the person's own config

    @property
    def person(self) -> PersonConfig:
        return PersonConfig(brake=self.brake, accelerate=self.accelerate)


DriveSchema = _twin(DriveConfig, "DriveSchema")


@dataclass
class DriveRootSchema(RootSchema):
    drive: DriveSchema = field(default_factory=DriveSchema)  # type: ignore[valid-type]


ConfigStore.instance().store(name="drive_schema", node=DriveRootSchema)
