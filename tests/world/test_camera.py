import cv2
import numpy as np
import pytest

from dqn_btom import presets
from dqn_btom.world import Camera, CameraConfig, World, WorldConfig, load_weather

DISTANCES = [5.0, 7.5, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0]
BODY_HEIGHT = 0.61  # m: a band of the lead's rear that is body colour across its full width


def body_width_px(camera: Camera, distance: float) -> int:
    """The lead's width in pixels, measured on one image row by its body-colour mask."""
    image = camera.render(distance).astype(int)
    body = np.asarray(camera.weather.lead_body)
    row = int(
        camera.config.height * camera.config.horizon
        + camera.config.focal / distance * (camera.config.mount_height - BODY_HEIGHT)
    )
    mask = np.abs(image[row] - body).max(axis=1) <= 12
    return int(mask.sum())


def test_lead_width_in_pixels_is_inversely_proportional_to_distance():
    camera = Camera(CameraConfig(height=720, width=1280), load_weather("clear_noon"))
    widths = {d: body_width_px(camera, d) for d in DISTANCES}
    reference = widths[15.0] * 15.0
    for distance, width in widths.items():
        assert width * distance == pytest.approx(reference, rel=0.10), (distance, width)
        assert width == pytest.approx(camera.config.apparent_width(distance), rel=0.10)


@pytest.mark.parametrize("distance", DISTANCES)
def test_default_frame_is_the_area_average_of_a_fine_camera(distance):
    """72x128 pixels hold the same lead as 720x1280 ones averaged down: no width is lost to aliasing."""
    weather = load_weather("clear_noon")
    coarse = Camera(CameraConfig(), weather)
    fine = Camera(CameraConfig(height=720, width=1280), weather)
    low = coarse.render(distance).astype(float)
    averaged = cv2.resize(fine.render(distance), (128, 72), interpolation=cv2.INTER_AREA).astype(float)
    half = coarse.config.apparent_width(distance) / 2 + 2
    u0, u1 = int(64 - half), int(np.ceil(64 + half))
    v0 = int(coarse.config.height * coarse.config.horizon + coarse.config.focal / distance * (1.4 - 1.5)) - 1
    v1 = int(np.ceil(coarse.config.height * coarse.config.horizon + coarse.config.focal / distance * 1.4)) + 1
    assert np.abs(low - averaged)[v0:v1, u0:u1].mean() < 3.0
    # and the lead is really there: without it the patch differs a lot
    empty = coarse.render(1e9).astype(float)
    assert np.abs(low - empty)[v0:v1, u0:u1].mean() > 10.0


def test_lane_marks_stream_past_with_the_odometer():
    camera = Camera(CameraConfig(), load_weather("clear_noon"))
    still = camera.render(20.0, odometer=0.0)
    moved = camera.render(20.0, odometer=1.5)
    one_period = camera.render(20.0, odometer=camera.config.dash_period)
    assert np.abs(still.astype(int) - moved).sum() > 0
    np.testing.assert_array_equal(still, one_period)


def test_brake_lights_light_up_when_braking():
    camera = Camera(CameraConfig(height=360, width=640), load_weather("clear_noon"))
    cruising, braking = (
        camera.render(10.0, braking=False).astype(int),
        camera.render(10.0, braking=True).astype(int),
    )
    changed = np.abs(braking - cruising).max(axis=2) > 0
    assert changed.any()
    assert (braking[changed][:, 0] > cruising[changed][:, 0]).all()  # redder where anything changed


def region_contrast(camera: Camera, distance: float) -> tuple[float, float]:
    """How far the lead's pixels stand out from the road they hide: the mean colour distance between
    the frame and the same frame without the lead (same noise), absolute and over the brightness."""
    cfg = camera.config
    with_lead = camera.render(distance, rng=np.random.default_rng(0)).astype(float)
    road = camera.render(1e9, rng=np.random.default_rng(0)).astype(float)
    k, cy = cfg.focal / distance, cfg.height * cfg.horizon
    v0, v1 = int(cy + k * (1.4 - 1.45)) + 1, int(cy + k * 1.4) - 1
    half = int(k * 0.9) - 1
    patch = np.s_[v0:v1, cfg.width // 2 - half : cfg.width // 2 + half]
    difference = float(np.linalg.norm(with_lead[patch] - road[patch], axis=-1).mean())
    return difference, difference / float(road[patch].mean())


@pytest.mark.parametrize("distance", [8.0, 15.0, 30.0])
def test_wet_sunset_lead_is_harder_to_tell_from_the_road_than_in_clear_noon(distance):
    clear = Camera(CameraConfig(), load_weather("clear_noon"))
    wet = Camera(CameraConfig(), load_weather("wet_sunset"))
    clear_diff, clear_weber = region_contrast(clear, distance)
    wet_diff, wet_weber = region_contrast(wet, distance)
    assert wet_diff < clear_diff
    assert wet_weber < clear_weber


def test_fog_fades_the_lead_with_distance_faster_than_clear_air():
    clear = Camera(CameraConfig(), load_weather("clear_noon"))
    fog = Camera(CameraConfig(), load_weather("fog"))
    ratio = lambda camera: region_contrast(camera, 40.0)[0] / region_contrast(camera, 8.0)[0]  # noqa: E731
    assert ratio(fog) < 0.6 * ratio(clear)


def test_at_night_the_taillights_outshine_the_far_lead_body():
    camera = Camera(CameraConfig(height=360, width=640), load_weather("clear_night"))
    image = camera.render(40.0).astype(float)
    cfg = camera.config
    k, cy = cfg.focal / 40.0, cfg.height * cfg.horizon
    row = int(cy + k * (1.4 - 0.82))
    tail = image[row, int(320 - k * 0.85)]
    body = image[int(cy + k * (1.4 - 0.6)), 320]
    assert tail[0] > 2 * body.max()


def test_same_generator_seed_gives_the_same_noisy_frame():
    camera = Camera(CameraConfig(), load_weather("wet_sunset"))
    first = camera.render(12.0, rng=np.random.default_rng(7))
    again = camera.render(12.0, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(first, again)
    frames = {camera.render(12.0, rng=np.random.default_rng(s)).tobytes() for s in range(8)}
    assert len(frames) > 1  # the sensor noise really varies


def test_worlds_of_one_camera_and_weather_share_one_camera_that_renders_as_a_camera_of_its_own():
    config = WorldConfig(weather="wet_sunset")
    first, second = World(config), World(config)
    assert first.camera is second.camera
    assert World(WorldConfig(weather="clear_noon")).camera is not first.camera
    own = Camera(config.camera, load_weather("wet_sunset"))
    for distance, braking in ((6.0, True), (14.0, False), (40.0, True)):
        seen = [c.render(distance, 3.0, braking, np.random.default_rng(5)) for c in (first.camera, own)]
        np.testing.assert_array_equal(*seen)


@pytest.mark.parametrize("name", presets.available("weather"))
@pytest.mark.parametrize("size", [(72, 128), (720, 1280)])
def test_every_weather_renders_rgb_uint8_at_both_sizes(name, size):
    camera = Camera(CameraConfig(height=size[0], width=size[1]), load_weather(name))
    image = camera.render(10.0, odometer=3.0, braking=True, rng=np.random.default_rng(0))
    assert image.shape == (*size, 3) and image.dtype == np.uint8


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"height": 0}, "image size must be positive"),
        ({"width": -5}, "image size must be positive"),
        ({"height": 8}, "16 to 8192 pixels a side"),
        ({"fov_deg": 200.0}, "fov_deg"),
        ({"lanes": 2}, "lanes must be odd"),
    ],
)
def test_bad_camera_fails_at_construction(kwargs, error):
    with pytest.raises(ValueError, match=error):
        CameraConfig(**kwargs)


def test_cameras_of_one_size_and_noise_share_one_read_only_noise_bank():
    wet, small = load_weather("wet_sunset"), CameraConfig(height=16, width=32)
    first, second = Camera(small, wet), Camera(small, wet)
    assert first._noise_pos is second._noise_pos and not first._noise_pos.flags.writeable
    other = Camera(CameraConfig(height=18, width=32), wet)
    assert other._noise_pos.shape[1:3] == (18, 32)  # another size draws its own
    frame = first.render(10.0, rng=np.random.default_rng(1))
    assert np.array_equal(frame, second.render(10.0, rng=np.random.default_rng(1)))
