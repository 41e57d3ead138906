"""The light on the floor, as it differs from one day (or sitting) to the next.

The thesis (Sections 3.1, 4.1 and 5.2) took its survey over several days
and its test images on yet another, in a living room lit through windows,
and names the result as a main cause of mismatches: changes that are not a
single multiplication of the image. :class:`DayLight` is the light of one
sitting; :class:`LightingModel` draws one at random. All quantities act on
linear light (before the camera's gamma), where light physically adds and
multiplies.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class DayLight:
    """The light during one sitting of the robot.

    Attributes
    ----------
    gain : float
        Daylight level × exposure, relative to a reference day (linear).
    flare : float
        Light added everywhere, as a fraction of full scale: veiling glare
        in the lens and ambient skylight on the floor.
    gradient : float
        Fractional change of illumination across the camera's footprint (from
        one edge of the image to the other, along ``gradient_angle``): window
        light grazes the floor and the robot's own body shades one side.
        It moves with the robot, so every frame of a sitting carries it.
    gradient_angle : float
        Direction, in image axes (radians, from +u towards +v), in which the
        light grows.
    room_gradient : float
        Fractional change of illumination across ``room_size_m`` of floor,
        fixed to the floor: farther from the window it is darker.
    room_angle : float
        Direction of growth in floor axes (radians).
    room_centre_m : (float, float)
        Where the room field equals 1.
    room_size_m : float
    white_balance : (float, float, float)
        BGR channel gains: daylight is bluer than lamplight, and the camera's
        auto white balance settles differently each time (mostly along the
        blue–amber axis of colour temperature, a little along green–magenta).
    flicker : float
        Standard deviation of a frame-to-frame gain (mains-powered lamps
        beating with the exposure, auto exposure hunting).
    sun : float
        Sunlight through a window (the ``hard`` set): the sunlit floor gets
        ``1 + sun`` times the light of the shade; 0 for none.
    sun_angle : float
        Direction across the window's bars, in floor axes (radians).
    sun_period_m, sun_bar_m, sun_phase_m : float
        The window's panes repeat every ``sun_period_m`` on the floor; each
        bar (mullion, frame) casts a shadow ``sun_bar_m`` wide, the first at
        ``sun_phase_m`` along ``sun_angle``.
    sun_penumbra_m : float
        Width of the shadow edges: the sun's 0.53° disc seen from the floor
        through a bar 1.5–2 m away.
    """

    gain: float = 1.0
    flare: float = 0.0
    gradient: float = 0.0
    gradient_angle: float = 0.0
    room_gradient: float = 0.0
    room_angle: float = 0.0
    room_centre_m: tuple[float, float] = (0.0, 0.0)
    room_size_m: float = 2.5
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    flicker: float = 0.0
    sun: float = 0.0
    sun_angle: float = 0.0
    sun_period_m: float = 0.6
    sun_bar_m: float = 0.06
    sun_phase_m: float = 0.0
    sun_penumbra_m: float = 0.015

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class LightingModel:
    """How much the light of a sitting varies, and a way to draw one.

    The defaults are physical magnitudes for a room lit by a window (see
    ``docs/synthetic-data.md``): day-to-day exposure ±25% (one standard
    deviation of the log, clipped at 2σ), 0–3% flare, a 15–40% gradient
    across the footprint, a 10–30% fall-off across the room, ±5% colour
    temperature and ±1.5% tint of the white balance and 1.5% flicker. Set a field to 0 (or a range to ``(0, 0)``) to switch a nuisance off.
    """

    gain_log_sigma: float = 0.4
    flare: tuple[float, float] = (0.0, 0.04)
    gradient: tuple[float, float] = (0.3, 0.8)
    room_gradient: tuple[float, float] = (0.10, 0.30)
    temperature_sigma: float = 0.05
    tint_sigma: float = 0.015
    flicker: float = 0.015
    sun: tuple[float, float] = (0.0, 0.0)
    sun_period_m: tuple[float, float] = (0.5, 0.8)
    sun_bar_m: tuple[float, float] = (0.04, 0.08)
    sun_penumbra_m: float = 0.015

    def draw(self, rng: np.random.Generator, *, room_centre_m: tuple[float, float] = (0.0, 0.0),
             room_size_m: float = 2.5) -> DayLight:
        """Draw the light of one sitting.

        Parameters
        ----------
        rng : numpy.random.Generator
        room_centre_m, room_size_m
            Where the room's fall-off is 1, and over how far it changes by
            ``room_gradient`` (the survey area).

        Returns
        -------
        DayLight
        """
        log_gain, temperature, tint = (float(np.clip(rng.normal(0.0, sigma), -2 * sigma, 2 * sigma))
                                       for sigma in (self.gain_log_sigma, self.temperature_sigma,
                                                     self.tint_sigma))
        balance = np.exp([temperature, tint, -temperature])      # B, G, R
        sun = {}
        if self.sun[1] > 0:        # drawn only when asked for: the other days' draws stay as they were
            period = float(rng.uniform(*self.sun_period_m))
            sun = {"sun": float(rng.uniform(*self.sun)), "sun_angle": float(rng.uniform(-math.pi, math.pi)),
                   "sun_period_m": period, "sun_bar_m": float(rng.uniform(*self.sun_bar_m)),
                   "sun_phase_m": float(rng.uniform(0.0, period)), "sun_penumbra_m": float(self.sun_penumbra_m)}
        return DayLight(
            gain=math.exp(log_gain),
            flare=float(rng.uniform(*self.flare)),
            gradient=float(rng.uniform(*self.gradient)),
            gradient_angle=float(rng.uniform(-math.pi, math.pi)),
            room_gradient=float(rng.uniform(*self.room_gradient)),
            room_angle=float(rng.uniform(-math.pi, math.pi)),
            room_centre_m=(float(room_centre_m[0]), float(room_centre_m[1])),
            room_size_m=float(room_size_m),
            white_balance=tuple(float(b / balance.mean()) for b in balance),
            flicker=float(self.flicker), **sun)


def sunlit(light: DayLight, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
    """Illumination factor of the window's sun at floor points, averaging 1 over the floor.

    Inside a pane's light the floor gets ``1 + sun`` times the shade's
    light, under a bar's shadow 1; the edges ramp over ``sun_penumbra_m``.
    Divided by the mean over the floor, since auto exposure meters the
    average: the sun redistributes the light rather than adding a level.
    """
    along = math.cos(light.sun_angle) * x_m + math.sin(light.sun_angle) * y_m - light.sun_phase_m
    p = np.mod(along, light.sun_period_m)
    bar = light.sun_bar_m
    inside = np.where(p < bar, -np.minimum(p, bar - p), np.minimum(p - bar, light.sun_period_m - p))
    lit = np.clip(0.5 + inside / light.sun_penumbra_m, 0.0, 1.0)
    duty = 1.0 - bar / light.sun_period_m
    return ((1.0 + light.sun * lit) / (1.0 + light.sun * duty)).astype(np.float32)
