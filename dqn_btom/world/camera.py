"""A fast dashcam: pinhole projection of a straight road, the lead's rear, and the weather's optics.

Everything that does not move is computed once per (camera, weather): the sky, the road with its
solid edge lines and per-row fog and headlight fall-off, the glare overlay and a bank of sensor-noise
frames. Per frame only the dashed lane marks (their longitudinal phase follows the ego's odometer), the
lead's rear and the additive glare and noise are drawn. The lead is integrated over every pixel exactly
(area coverage), so its width in pixels is focal * width / distance even when it spans two pixels: a
72x128 frame is the 720x1280 one averaged down, and distance stays readable. A 72x128 frame takes tens
of microseconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from dqn_btom import presets
from dqn_btom.world.sensor_noise import noise_bank
from dqn_btom.world.weather import Weather

_MAX_SIDE = 8192  # pixels; the coverage table below is precomputed up to this size
_NOISE_BANK_BYTES = 64 * 2**20
_MAX_ROAD_DISTANCE = 400.0  # m; rows nearer the horizon than this show the road at this distance


@dataclass(frozen=True)
class CameraConfig:
    """Dashcam geometry and the scene's fixed dimensions (metres, degrees, pixels)."""

    height: int = 72
    width: int = 128
    fov_deg: float = 60.0
    mount_height: float = 1.4
    horizon: float = 0.45
    lane_width: float = 3.5
    lanes: int = 3
    mark_width: float = 0.15
    dash_length: float = 3.0
    dash_period: float = 12.0
    lead_width: float = 1.8
    lead_height: float = 1.5
    noise_frames: int = 32

    def __post_init__(self) -> None:
        presets.require_finite(self, "camera")
        if self.height <= 0 or self.width <= 0:
            raise ValueError(f"image size must be positive, got height={self.height}, width={self.width}")
        if not (16 <= self.height <= _MAX_SIDE and 16 <= self.width <= _MAX_SIDE):
            raise ValueError(f"image must be 16 to {_MAX_SIDE} pixels a side, got {self.height}x{self.width}")
        if not 10.0 <= self.fov_deg <= 150.0:
            raise ValueError(f"camera fov_deg must lie in [10, 150], got {self.fov_deg}")
        if not 0.05 <= self.horizon <= 0.9:
            raise ValueError(f"camera horizon must lie in [0.05, 0.9] of the height, got {self.horizon}")
        positive = ("mount_height", "lane_width", "mark_width", "dash_length", "lead_width", "lead_height")
        for key in positive:
            if getattr(self, key) <= 0:
                raise ValueError(f"camera {key} must be positive, got {getattr(self, key)}")
        if self.dash_period <= self.dash_length:
            raise ValueError("camera dash_period must exceed dash_length")
        if self.lanes < 1 or self.lanes % 2 == 0:
            raise ValueError(f"camera lanes must be odd (the ego drives in the middle one), got {self.lanes}")
        if self.noise_frames < 1:
            raise ValueError(f"camera noise_frames must be >= 1, got {self.noise_frames}")

    @property
    def focal(self) -> float:
        """Focal length in pixels, from the horizontal field of view."""
        return 0.5 * self.width / math.tan(math.radians(0.5 * self.fov_deg))

    def apparent_width(self, distance: float) -> float:
        """The lead's width in pixels at ``distance`` metres (what the pixels must encode)."""
        return self.focal * self.lead_width / distance


# The lead's rear as a grid of bands (heights, m) by segments (lateral offsets as shares of the half
# width). Each cell holds one palette entry; rendering integrates every cell over every pixel exactly.
_TRANSPARENT, _BODY, _WINDOW, _DARK, _LAMP, _THIRD, _REFLECTION = range(7)
_Y_BREAKS = (-0.92, -0.1, 0.0, 0.35, 0.5, 0.72, 0.92, 0.95, 1.38, 1.40, 1.46, 1.5)
_X_BREAKS = (-1.0, -0.88, -0.7, -0.25, 0.25, 0.7, 0.88, 1.0)
_T, _B, _W, _D, _L, _M, _R = _TRANSPARENT, _BODY, _WINDOW, _DARK, _LAMP, _THIRD, _REFLECTION
_LEAD_CELLS = np.array(
    [  # one row per band, bottom (the taillights' mirror image in a wet road) to top (the roof)
        [_T, _R, _T, _T, _T, _R, _T],  # -0.92 .. -0.10  reflection of the taillights
        [_T, _T, _T, _T, _T, _T, _T],  # -0.10 .. 0.00
        [_D, _D, _D, _D, _D, _D, _D],  # 0.00 .. 0.35    wheels and shadow
        [_D, _D, _D, _D, _D, _D, _D],  # 0.35 .. 0.50    bumper
        [_B, _B, _B, _B, _B, _B, _B],  # 0.50 .. 0.72    body
        [_L, _L, _B, _B, _B, _L, _L],  # 0.72 .. 0.92    taillights
        [_B, _B, _B, _B, _B, _B, _B],  # 0.92 .. 0.95
        [_B, _W, _W, _W, _W, _W, _B],  # 0.95 .. 1.38    rear window
        [_B, _B, _B, _B, _B, _B, _B],  # 1.38 .. 1.40
        [_B, _B, _B, _M, _B, _B, _B],  # 1.40 .. 1.46    third brake light
        [_B, _B, _B, _B, _B, _B, _B],  # 1.46 .. 1.50    roof
    ],
    dtype=np.intp,
)


_PIXEL_STARTS = np.arange(_MAX_SIDE, dtype=np.float32)[:, None]


def _pixel_coverage(edges: np.ndarray, first: int, count: int) -> np.ndarray:
    """Share of each pixel [i, i+1) (i = first ... first+count-1) inside each interval of ``edges``."""
    inside = edges - _PIXEL_STARTS[first : first + count]  # how far each edge lies into each pixel
    np.clip(inside, 0.0, 1.0, out=inside)
    return inside[:, 1:] - inside[:, :-1]


class Camera:
    """Renders the dashcam frame for one camera geometry and one weather."""

    def __init__(self, config: CameraConfig, weather: Weather) -> None:
        self.config = config
        self.weather = weather
        self._f = config.focal
        self._cx = 0.5 * config.width
        self._cy = config.horizon * config.height
        self._background = self._build_background()
        self._build_dashed_marks()
        self._glare = self._build_glare()
        self._noise_pos, self._noise_neg = self._build_noise()
        self._fog = np.asarray(weather.fog_colour, np.float32)
        self._build_lead_tables()

    # ----------------------------------------------------------------- colour model, shared by all parts
    def _light(self, distance: np.ndarray, lateral: np.ndarray) -> np.ndarray:
        """Share of full light on a surface: ambient, plus the ego's headlight beam at night."""
        w = self.weather
        if not w.headlights:
            return np.full(np.broadcast(distance, lateral).shape, w.illumination, dtype=np.float32)
        beam_half_width = 1.5 + 0.12 * distance
        beam = np.exp(-((lateral / beam_half_width) ** 2)) / (1.0 + (distance / w.headlight_range) ** 2)
        return (w.illumination + (1.0 - w.illumination) * beam).astype(np.float32)

    def _atmosphere(self, colour: np.ndarray, distance: np.ndarray) -> np.ndarray:
        """Fog (Koschmieder: transmission exp(-k d)) and the weather's contrast loss."""
        w = self.weather
        if w.fog_density > 0:
            transmission = np.exp(-w.fog_density * distance)[..., None]
            colour = colour * transmission + np.asarray(w.fog_colour, np.float32) * (1.0 - transmission)
        return 128.0 + w.contrast * (colour - 128.0)

    # ----------------------------------------------------------------------------- static layers
    def _row_distances(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground distance seen by each row: at the middle of its ground part, its top and its bottom edge.

        The row that holds the horizon sees ground only below it; rows above see none (distance capped).
        """
        rows = np.arange(self.config.height, dtype=np.float64)
        f_h = self._f * self.config.mount_height

        def ground_at(v: np.ndarray) -> np.ndarray:
            return np.minimum(f_h / np.maximum(v - self._cy, 1e-9), _MAX_ROAD_DISTANCE)

        middle = 0.5 * (np.maximum(rows, self._cy) + rows + 1.0)
        return ground_at(middle), ground_at(rows), ground_at(rows + 1.0)

    def _lateral_coverage(self, distance: np.ndarray, x_from: float, x_to: float) -> np.ndarray:
        """Share of each pixel's width covered by the lateral band [x_from, x_to] m, per row and column."""
        cols = np.arange(self.config.width, dtype=np.float64)
        scale = distance[:, None] / self._f  # metres per pixel at each row
        left = (cols[None, :] - self._cx) * scale
        right = left + scale
        overlap = np.clip(np.minimum(right, x_to) - np.maximum(left, x_from), 0.0, None)
        return overlap / scale

    def _build_background(self) -> np.ndarray:
        cfg, w = self.config, self.weather
        rows = np.arange(cfg.height, dtype=np.float64)
        # Share of each row above the horizon: the horizon's own row mixes sky and ground, as a finer
        # camera averaged down would.
        self._sky_share = np.clip(self._cy - rows, 0.0, 1.0)[:, None, None].astype(np.float32)
        t = (0.5 * (rows + np.minimum(rows + 1.0, self._cy)) / max(self._cy, 1.0))[:, None]
        sky = np.asarray(w.sky_zenith, np.float32) * (1 - t) + np.asarray(w.sky_horizon, np.float32) * t
        sky = self._atmosphere(sky, np.full(cfg.height, _MAX_ROAD_DISTANCE))
        image = np.repeat(sky[:, None, :], cfg.width, axis=1).astype(np.float32)
        self._sky = image.copy()

        self._ground_rows = np.flatnonzero(self._sky_share[:, 0, 0] < 1.0)
        z = self._row_distances()[0][self._ground_rows]
        s = (z / (z + 30.0))[:, None, None]
        road = np.asarray(w.road_near, np.float32) * (1 - s) + np.asarray(w.road_far, np.float32) * s
        verge = np.broadcast_to(np.asarray(w.verge, np.float32), road.shape)
        half_road = 0.5 * cfg.lanes * cfg.lane_width
        on_road = self._lateral_coverage(z, -half_road, half_road)[..., None]
        ground = verge + on_road * (road - verge)
        mark = np.asarray(w.lane_mark, np.float32)
        for edge in (-half_road, half_road - cfg.mark_width):
            cover = self._lateral_coverage(z, edge, edge + cfg.mark_width)[..., None]
            ground = ground + cover * (mark - ground)
        self._ground_plain = ground  # before light and atmosphere, for the dashed marks below
        image[self._ground_rows] = self._compose_ground(ground, z)
        return np.clip(image + 0.5, 0, 255).astype(np.uint8)

    def _compose_ground(self, colour: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Ground colours of the ground rows, shaded, then mixed with the sky where a row holds both."""
        share = self._sky_share[self._ground_rows]
        return share * self._sky[self._ground_rows] + (1.0 - share) * self._shade_ground(colour, z)

    def _shade_ground(self, colour: np.ndarray, z: np.ndarray) -> np.ndarray:
        cols = np.arange(self.config.width, dtype=np.float64) + 0.5
        lateral = (cols[None, :] - self._cx) * z[:, None] / self._f
        light = self._light(z[:, None], lateral)[..., None] if self.weather.headlights else 1.0
        return self._atmosphere(colour * light, np.broadcast_to(z[:, None], colour.shape[:2]))

    def _build_dashed_marks(self) -> None:
        """Pixels the dashed lane lines can cover, their colours unpainted and fully painted."""
        cfg = self.config
        middle, top, bottom = self._row_distances()
        z = middle[self._ground_rows]
        painted = self._ground_plain.copy()
        any_cover = np.zeros(painted.shape[:2], bool)
        for lane in range(1, cfg.lanes):
            x = -0.5 * cfg.lanes * cfg.lane_width + lane * cfg.lane_width - 0.5 * cfg.mark_width
            cover = self._lateral_coverage(z, x, x + cfg.mark_width)
            painted += cover[..., None] * (np.asarray(self.weather.lane_mark, np.float32) - painted)
            any_cover |= cover > 0
        rows, cols = np.nonzero(any_cover)
        plain = self._background[self._ground_rows][rows, cols].astype(np.float32)
        full = np.clip(self._compose_ground(painted, z)[rows, cols], 0, 255)
        self._mark_index = (self._ground_rows[rows] * cfg.width + cols).astype(np.intp)
        self._mark_plain = plain
        self._mark_delta = full - plain
        near, far = bottom[self._ground_rows][rows], top[self._ground_rows][rows]  # the top edge sees farther
        self._mark_span = np.concatenate((near, far))
        self._mark_inv_len = 1.0 / np.maximum(far - near, 1e-9)

    def _dash_coverage(self, odometer: float) -> np.ndarray:
        """Share of each mark pixel's ground interval covered by dashes, at this odometer reading."""
        period, length = self.config.dash_period, self.config.dash_length
        x = self._mark_span + odometer  # [near edges | far edges], metres along the road
        painted = np.floor(x / period) * length + np.minimum(np.mod(x, period), length)  # dash in [0, x]
        n = len(self._mark_index)
        return (painted[n:] - painted[:n]) * self._mark_inv_len

    def _build_glare(self) -> np.ndarray | None:
        w, cfg = self.weather, self.config
        if w.glare_strength <= 0:
            return None
        v, u = np.mgrid[0 : cfg.height, 0 : cfg.width].astype(np.float32) + 0.5
        su, sv = w.glare_position[0] * cfg.width, w.glare_position[1] * cfg.height
        r = np.hypot(u - su, v - sv) / (w.glare_radius * cfg.width)
        intensity = w.glare_strength * (np.exp(-(r**2)) + 0.15)  # bloom plus a veil over the whole lens
        # The low sun's streak mirrored in a wet road, below the sun.
        streak = np.exp(-(((u - su) / (0.06 * cfg.width)) ** 2)) * np.exp(
            -np.abs(v - self._cy) / (0.35 * cfg.height)
        )
        intensity += w.glare_strength * w.wetness * 0.6 * streak * (v > self._cy)
        overlay = intensity[..., None] * (np.asarray(w.glare_colour, np.float32) / 255.0)
        return np.clip(overlay + 0.5, 0, 255).astype(np.uint8)

    def _build_noise(self) -> tuple[np.ndarray | None, np.ndarray | None]:
        w, cfg = self.weather, self.config
        if w.noise_std <= 0:
            return None, None
        frame_bytes = cfg.height * cfg.width * 3
        count = int(max(1, min(cfg.noise_frames, _NOISE_BANK_BYTES // (2 * frame_bytes))))
        return noise_bank(float(w.noise_std), cfg.height, cfg.width, count)

    # ---------------------------------------------------------------------------------- per frame
    def render(
        self,
        distance: float,
        odometer: float = 0.0,
        braking: bool = False,
        rng: np.random.Generator | None = None,
        out: np.ndarray | None = None,
    ) -> np.ndarray:
        """The RGB uint8 HxWx3 frame with the lead ``distance`` m ahead of the camera.

        ``odometer`` (m) phases the dashed lane marks so they stream past with the ego's speed;
        ``braking`` lights the brake lights; ``rng`` picks the sensor-noise frame.
        """
        image = out if out is not None else np.empty_like(self._background)
        np.copyto(image, self._background)
        flat = image.reshape(-1, 3)
        coverage = self._dash_coverage(odometer)[:, None]
        flat[self._mark_index] = (self._mark_plain + coverage * self._mark_delta + 0.5).astype(np.uint8)
        if 0.0 < distance < 1e4:
            self._draw_lead(image, max(distance, 0.3), braking)
        if self._glare is not None:
            cv2.add(image, self._glare, dst=image)
        if self._noise_pos is not None:
            k = int(rng.integers(len(self._noise_pos))) if rng is not None else 0
            cv2.add(image, self._noise_pos[k], dst=image)
            cv2.subtract(image, self._noise_neg[k], dst=image)
        return image

    def _build_lead_tables(self) -> None:
        """Per-frame constants of the lead: base colours per palette entry, by brake-light state."""
        w = self.weather
        entries = np.zeros((2, 7, 3), np.float32)  # [braking][entry] -> RGB before light and fog
        for braking in (0, 1):
            entries[braking, _BODY] = w.lead_body
            entries[braking, _WINDOW] = w.lead_window
            entries[braking, _DARK] = w.lead_dark
            entries[braking, _LAMP] = w.brake_light if braking else w.taillight
            entries[braking, _THIRD] = w.brake_light if braking else w.lead_body
            entries[braking, _REFLECTION] = entries[braking, _LAMP]
        # Lamps (and their reflections) glow by themselves; the rest reflect the light that falls on them.
        glowing = np.zeros((2, 7, 1), np.float32)
        glowing[:, [_LAMP, _REFLECTION]] = 1.0
        glowing[1, _THIRD] = 1.0
        self._lead_glowing = entries * glowing
        self._lead_reflective = entries * (1.0 - glowing)
        alpha = np.array([0, 1, 1, 1, 1, 1, w.wetness], np.float32)[:, None]
        self._lead_gain = w.contrast * alpha
        self._lead_offset = 128.0 * (1.0 - w.contrast) * alpha
        self._palette = np.concatenate((np.zeros((7, 3), np.float32), alpha), axis=1)
        self._cells_index = _LEAD_CELLS[::-1].reshape(-1)  # top band first, as rows grow downwards
        self._x_breaks = 0.5 * self.config.lead_width * np.asarray(_X_BREAKS, np.float32)
        self._y_breaks = self.config.mount_height - self.config.lead_height / 1.5 * np.asarray(
            _Y_BREAKS[::-1], np.float32
        )

    def _lead_palette(self, z: float, braking: bool) -> np.ndarray:
        """Premultiplied RGBA of every palette entry, lit, fogged and contrast-reduced for distance z."""
        w = self.weather
        light = float(self._light(np.float32(z), np.float32(0.0))) if w.headlights else w.illumination
        palette = self._palette
        rgb = palette[:, :3]
        np.multiply(self._lead_reflective[int(braking)], light, out=rgb)
        rgb += self._lead_glowing[int(braking)]
        if w.fog_density > 0:
            transmission = math.exp(-w.fog_density * z)
            rgb *= transmission
            rgb += self._fog * (1.0 - transmission)
        rgb *= self._lead_gain  # contrast, times alpha: premultiplied
        rgb += self._lead_offset
        return palette

    def _draw_lead(self, image: np.ndarray, z: float, braking: bool) -> None:
        """Composite the lead's rear with exact area coverage, so its width in pixels is f * W / z."""
        cfg = self.config
        k = self._f / z
        u_edges = self._cx + k * self._x_breaks
        v_edges = self._cy + k * self._y_breaks
        u0, u1 = max(int(u_edges[0]), 0), min(math.ceil(u_edges[-1]), cfg.width)
        v0, v1 = max(int(v_edges[0]), 0), min(math.ceil(v_edges[-1]), cfg.height)
        if u1 <= u0 or v1 <= v0:
            return
        cover_u = _pixel_coverage(u_edges, u0, u1 - u0)  # (columns, segments)
        cover_v = _pixel_coverage(v_edges, v0, v1 - v0)  # (rows, bands)
        cells = self._lead_palette(z, braking)[self._cells_index].reshape(len(_Y_BREAKS) - 1, -1)
        per_row = (cover_v @ cells).reshape(v1 - v0, len(_X_BREAKS) - 1, 4)
        rgba = np.matmul(cover_u, per_row)  # (rows, columns, RGBA): both integrals, exactly
        region = image[v0:v1, u0:u1]
        blended = region * (1.0 - rgba[..., 3:]) + rgba[..., :3]
        np.copyto(region, blended + 0.5, casting="unsafe")
