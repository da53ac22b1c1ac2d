import json

import cv2
import pytest

from dqn_btom.render import main


def test_render_writes_an_mp4_and_png_pairs_with_a_hud(tmp_path, capsys):
    main(
        [
            "--weather",
            "wet_sunset",
            "--lead",
            "hard_braking",
            "--seconds",
            "2",
            "--samples",
            "3",
            "--out",
            str(tmp_path),
        ]
    )
    written = json.loads(capsys.readouterr().out)
    video = cv2.VideoCapture(str(tmp_path / written["video"]))
    assert video.isOpened()
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == written["frames"] == 40
    ok, frame = video.read()
    assert ok and frame.shape[1] == 4 * 128 and frame.shape[0] > 4 * 72  # enlarged, HUD strip below
    agents = sorted(tmp_path.glob("agent_*.png"))
    huds = sorted(tmp_path.glob("hud_*.png"))
    assert len(agents) == len(huds) == 3
    assert cv2.imread(str(agents[0])).shape == (72, 128, 3)  # exactly what the agent sees


def test_render_supports_the_papers_full_resolution(tmp_path, capsys):
    main(
        [
            "--height",
            "720",
            "--width",
            "1280",
            "--scale",
            "1",
            "--seconds",
            "0.2",
            "--samples",
            "1",
            "--out",
            str(tmp_path),
        ]
    )
    json.loads(capsys.readouterr().out)
    assert cv2.imread(str(next(tmp_path.glob("agent_*.png")))).shape == (720, 1280, 3)


def test_render_rejects_an_unknown_weather_with_the_valid_names(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--weather", "monsoon", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert (
        "unknown weather 'monsoon'; valid: clear_night, clear_noon, fog, wet_sunset"
        in capsys.readouterr().err
    )
    assert not any(tmp_path.iterdir())
