"""The simulated bow camera: the world file rendered by numpy ray casting, lit underwater.

One ray per pixel, all pixels at once (no Python loop over pixels): the rays are cast by the
world's own caster, the SONAR's (:meth:`rovcore.world.World.cast`: the pool's floor and steps,
its walls and the water surface, boxes, cylinders, ladders), and each hit is shaded with a
small underwater lighting model:

- **Ambient light** comes down from the surface and falls with depth d of the lit point,
  per colour channel (Beer–Lambert with the diffuse attenuation K_d):
  ``E_amb = E_s exp(-K_d d)``, lux.  Surfaces facing up get all of it, walls a part.
- **The lamps** are cones from the bow: luminous intensity ``I = P η / Ω`` (cd) inside the cone
  of half angle α₀ (Ω = 2π(1 − cos α₀) sr, η the LED's efficacy), fading to zero at its edge;
  at a point r_L from the lamp ``E_lamp = I f(α) cos(i) / r_L² · exp(-c r_L)``, lux.
- **The water between** the hit and the lens, at range r, passes ``T = exp(-c r)`` of the
  light per channel (c the beam attenuation; red goes first, so far things turn blue-green)
  and adds its own veiling glow ``L_w (1 − T)``: the far water looks like water, not black.
- **The water surface** seen from below is bright inside Snell's window (the sky through the
  surface, angles from the vertical up to asin(1/1.33) = 48.8°) and, beyond it, mirrors the
  dim water below (total internal reflection).
- **The sensor**: radiance × exposure, a soft shoulder instead of hard clipping, sRGB-like
  gamma, then Gaussian noise from a seeded generator, then 8 bits.

Frames are numbered nowhere and nothing here reads a clock: the same seed and the same poses
give the same frames.  Where the constants come from is written beside each of them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rovcore.kinematics import R_nb_euler
from rovcore.vehicle import VehicleFileError, read_vehicle_file
from rovcore.world import BOX, CYLINDER, FLOOR, LADDER, SURFACE, WALL, WATER, Hits, World

#: How far a ray is followed, m; beyond it the water's own glow is all that is left
#: (exp(-c r) < 1e-2 in every channel at 60 m with the default water).
MAX_RANGE_M = 60.0


@dataclass(frozen=True)
class LampConfig:
    """One lamp at the bow.

    Attributes
    ----------
    position : tuple of float
        Body frame, m, from the CG.
    direction : tuple of float
        Unit vector of the cone's axis, body frame.
    half_angle : float
        Cone half angle where the light has fallen to zero, rad.
    power_W : float
        Electrical power, W.
    """

    position: tuple[float, float, float] = (0.80, -0.09, 0.05)
    direction: tuple[float, float, float] = (0.9848, 0.0, 0.1736)
    half_angle: float = math.radians(35.0)
    power_W: float = 3.0


@dataclass(frozen=True)
class CameraConfig:
    """Pose and optics of the bow camera and its two lamps (the vehicle file's ``[camera]``
    and ``[[lamps]]``).

    Attributes
    ----------
    position : tuple of float
        Optical centre in the body frame, m, from the CG.
    tilt : float
        Optical axis pitched up from body x, rad (negative looks down).
    hfov : float
        Horizontal field of view, rad.
    lamps : tuple of LampConfig
        Lamp 1 (ROV_LAMP_1), lamp 2 (ROV_LAMP_2).
    """

    position: tuple[float, float, float] = (0.88, 0.0, 0.0)
    tilt: float = 0.0
    hfov: float = math.radians(70.0)
    lamps: tuple[LampConfig, ...] = (LampConfig(), LampConfig(position=(0.80, 0.09, 0.05)))

    @classmethod
    def load(cls, path: str | Path | None = None) -> CameraConfig:
        """Read ``[camera]`` and ``[[lamps]]`` from a vehicle file (default: the packaged one).

        Raises
        ------
        VehicleFileError
            One line naming the file and the key that is missing or wrong.
        """
        file, doc = read_vehicle_file(path)

        def number(table: dict, key: str, where: str) -> float:
            v = table.get(key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise VehicleFileError(f"{file}: {where}.{key}: must be a finite number, "
                                       f"got {v!r}")
            return float(v)

        def vector(table: dict, key: str, where: str) -> tuple[float, float, float]:
            v = table.get(key)
            if not isinstance(v, list) or len(v) != 3:
                raise VehicleFileError(f"{file}: {where}.{key}: must be 3 numbers, got {v!r}")
            return tuple(number({"x": x}, "x", f"{where}.{key}") for x in v)

        cam = doc.get("camera")
        if not isinstance(cam, dict):
            raise VehicleFileError(f"{file}: camera: missing ([camera] with position, "
                                   "tilt_deg, hfov_deg)")
        hfov = number(cam, "hfov_deg", "camera")
        if not 10.0 <= hfov <= 170.0:
            raise VehicleFileError(f"{file}: camera.hfov_deg: must be 10..170, got {hfov:g}")
        lamps = []
        tables = doc.get("lamps")
        if not isinstance(tables, list) or len(tables) != 2:
            raise VehicleFileError(f"{file}: lamps: needs two [[lamps]] tables (lamp 1, lamp 2)")
        for i, t in enumerate(tables):
            where = f"lamps[{i}]"
            d = np.array(vector(t, "direction", where))
            if abs(np.linalg.norm(d) - 1.0) > 1e-3:
                raise VehicleFileError(f"{file}: {where}.direction: must be a unit vector")
            half = number(t, "half_angle_deg", where)
            power = number(t, "power_W", where)
            if not 0.0 < half < 90.0 or power < 0.0:
                raise VehicleFileError(f"{file}: {where}: half_angle_deg must be in (0, 90) "
                                       "and power_W >= 0")
            lamps.append(LampConfig(vector(t, "position", where), tuple(d / np.linalg.norm(d)),
                                    math.radians(half), power))
        return cls(vector(cam, "position", "camera"), math.radians(number(cam, "tilt_deg",
                                                                            "camera")),
                   math.radians(hfov), tuple(lamps))


@dataclass(frozen=True)
class WaterOptics:
    """Light in the pool: the constants of the lighting model (module docstring).

    Per-channel values are (red, green, blue).  The attenuations are those of clear but not
    distilled pool water: pure water absorbs about 0.35, 0.06, 0.02 /m at 650, 550, 450 nm
    (Pope and Fry 1997); chlorinated pool water with some scattering roughly doubles the green
    and blue figures.  The ambient is a dimly lit indoor pool hall, so that at the pool's 4 m
    floor the lamps are what lets a pilot see (the issue's "dark at 4 m").
    """

    c_per_m: tuple[float, float, float] = (0.45, 0.12, 0.09)  #: beam attenuation c, 1/m
    K_d_per_m: tuple[float, float, float] = (1.4, 0.95, 0.9)  #: diffuse attenuation K_d, 1/m
    surface_lux: float = 60.0  #: E_s, illuminance just below the surface, lux (dim hall)
    #: Veiling radiance of the water relative to E_amb(d)/π at the camera's depth: the colour of
    #: "open water" (blue-green: the light the water scatters back is what it absorbs least).
    water_glow: tuple[float, float, float] = (0.02, 0.16, 0.22)
    sky_gain: float = 1.6  #: the sky in Snell's window relative to E_s/π (brighter than all)
    efficacy_lm_per_W: float = 100.0  #: white LED lamps, lm/W
    exposure: float = 0.06  #: sensor value per nit (cd/m²) before the shoulder
    noise_sigma: float = 2.0  #: read noise, 1 σ, in 8-bit counts
    ambient_side: float = 0.35  #: the part of E_amb a vertical surface receives


F32 = np.float32


class Camera:
    """The forward camera at the bow.

    Parameters
    ----------
    world : World
        What there is to see (the SONAR's world).
    config : CameraConfig, optional
        Pose, field of view and lamps (default: :meth:`CameraConfig.load` of the vehicle file).
    width, height : int
        Image size, pixels (320×240 by default; larger sizes cost in proportion).
    seed : int
        Seed of the sensor noise.
    optics : WaterOptics, optional
        The lighting constants.
    """

    def __init__(self, world: World, config: CameraConfig | None = None, width: int = 320,
                 height: int = 240, seed: int = 0, optics: WaterOptics | None = None) -> None:
        if not (16 <= width <= 4096 and 16 <= height <= 4096):
            raise ValueError(f"camera size must be 16..4096 pixels a side, got {width}x{height}")
        self.world, self.width, self.height = world, width, height
        self.config = config or CameraConfig.load()
        self.optics = o = optics or WaterOptics()
        self.rng = np.random.default_rng(seed)
        n = width * height
        #: Focal length, pixels: half the width spans half the horizontal field of view.
        self.focal_px = (width / 2) / math.tan(self.config.hfov / 2)
        # Pixel centres → unit rays in the camera frame (x forward, y right, z down, as the
        # body's), tilted into the body frame once: per frame only R_nb changes.
        u = (np.arange(width) + 0.5 - width / 2) / self.focal_px
        v = (np.arange(height) + 0.5 - height / 2) / self.focal_px
        uu, vv = np.meshgrid(u, v)
        rays = np.stack([np.ones_like(uu), uu, vv]).reshape(3, n)
        rays /= np.linalg.norm(rays, axis=0)
        c, s = math.cos(self.config.tilt), math.sin(self.config.tilt)
        R_bc = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # Ry(tilt): up is +
        self._rays_body = (R_bc @ rays).astype(F32)  # (3, N)
        self._c = np.array(o.c_per_m, dtype=F32)[:, None]  # (3, 1), broadcasts over pixels
        self._K_d = np.array(o.K_d_per_m, dtype=F32)[:, None]
        #: Luminous intensity of each lamp on its axis, cd: I = P η / Ω.
        self._lamp_cd = [lamp.power_W * o.efficacy_lm_per_W
                         / (2 * math.pi * (1 - math.cos(lamp.half_angle)))
                         for lamp in self.config.lamps]
        self._cos_snell = math.cos(math.asin(1 / 1.33))
        # The sensor's response as a table: exposed radiance x (indexed by sqrt(x / X_MAX),
        # fine where the eye is) → 8-bit value after the soft shoulder and the gamma.
        self._x_max = 8.0
        grid = self._x_max * np.linspace(0.0, 1.0, 4096) ** 2
        self._tone = (255.0 * (1.0 - np.exp(-grid)) ** (1 / 2.2)).astype(np.int16)
        # Noise: a seeded pool of read noise, counts; each frame reads it at a random offset
        # (drawing 3N fresh normals a frame would cost more than the whole render).
        self._noise = np.round(self.rng.standard_normal(3 * n + 65536) * o.noise_sigma
                               ).astype(np.int16)

    # ---- geometry ------------------------------------------------------------------------

    def _rays(self, eta) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(R_nb, vehicle position, lens position, (3, N) unit rays in NED) for pose η."""
        x, y, z, phi, theta, psi = (float(v) for v in eta)
        R_nb = R_nb_euler(phi, theta, psi)
        pos = np.array([x, y, z])
        origin = pos + R_nb @ np.array(self.config.position)
        origin[2] = max(origin[2], 0.02)  # a breached camera looks from just under the surface
        return R_nb, pos, origin, R_nb.astype(F32) @ self._rays_body

    def _cast(self, o: np.ndarray, d: np.ndarray) -> Hits:
        """The first surface along every ray (columns of ``d``, NED) from the point ``o``."""
        return self.world.cast(o, d.T, MAX_RANGE_M)

    # ---- what things look like -----------------------------------------------------------

    @staticmethod
    def _lines(x: np.ndarray, period: float, width: float, footprint: np.ndarray
               ) -> np.ndarray:
        """Coverage 0..1 of lines ``width`` wide every ``period`` along ``x`` (m), box-filtered
        over a pixel's ``footprint`` (m) so far tiles fade to their mean instead of aliasing."""
        dist = np.abs(x - period * np.round(x / period))
        cover = np.clip((width / 2 - dist) / np.maximum(footprint, 1e-4) + 0.5, 0.0, 1.0)
        blend = np.clip(footprint / period, 0.0, 1.0)
        return (1 - blend) * cover + blend * (width / period)

    def _albedo(self, h: Hits, p: np.ndarray, footprint: np.ndarray) -> np.ndarray:
        """Diffuse reflectance, (3, N), of what each ray hit, at the hit points ``p`` (3, N)."""
        w = self.world
        albedo = np.zeros((3, len(h.t)), dtype=F32)
        grout = np.array([[0.42], [0.46], [0.46]], dtype=F32)
        m = h.kind == FLOOR
        if m.any():
            n_, e_, fp = p[0, m], p[1, m], footprint[m]
            g = np.maximum(self._lines(n_, 0.25, 0.012, fp), self._lines(e_, 0.25, 0.012, fp))
            tile = np.array([[0.78], [0.84], [0.86]], dtype=F32)  # white pool tiles
            a = tile + g * (grout - tile)
            # Lane lines: 0.25 m wide on the lane centres (2.5 m lanes), ending 2 m from the
            # end walls in a 1 m cross bar, as on a competition pool's floor.
            mid = n_ - (w.north[1] + w.north[0]) / 2
            end = (w.north[1] - w.north[0]) / 2 - 2.0
            across = e_ - (w.east[0] + w.east[1]) / 2
            lane = self._lines(across, 2.5, 0.25, fp) * (np.abs(mid) < end)
            bar = (np.abs(np.abs(mid) - end) < 0.125) & (
                np.abs(across - 2.5 * np.round(across / 2.5)) < 0.5)
            lane = np.maximum(lane, bar)
            albedo[:, m] = a + lane * (np.array([[0.05], [0.08], [0.25]], dtype=F32) - a)
        m = h.kind == WALL
        if m.any():  # blue wall tiles, so the line where floor meets wall stands out
            along = np.where(np.abs(h.normal_n[m]) > 0.5, p[1, m], p[0, m])
            fp = footprint[m]
            g = np.maximum(self._lines(along, 0.25, 0.012, fp),
                           self._lines(p[2, m], 0.25, 0.012, fp))
            wall = np.array([[0.25], [0.45], [0.70]], dtype=F32)
            albedo[:, m] = wall + g * (0.6 * grout - wall)
        m = h.kind == BOX
        albedo[:, m] = np.array([[0.90], [0.50], [0.08]], dtype=F32)  # a safety-orange target
        m = h.kind == CYLINDER
        if m.any():  # a grey pillar with a dark band every metre of depth
            band = self._lines(p[2, m], 1.0, 0.1, footprint[m])
            albedo[:, m] = np.array([[0.65], [0.63], [0.58]], dtype=F32) * (1 - 0.8 * band)
        albedo[:, h.kind == LADDER] = np.array([[0.70], [0.70], [0.72]], dtype=F32)  # steel
        return albedo

    # ---- the frame ----------------------------------------------------------------------

    def render(self, eta, lamps=(False, False)) -> np.ndarray:
        """One frame from the vehicle pose η.

        Parameters
        ----------
        eta : sequence of 6 float
            Fossen's η = (x, y, z, φ, θ, ψ): position in NED, m, and roll, pitch, yaw, rad.
        lamps : (bool, bool)
            Lamp 1 and lamp 2 on.

        Returns
        -------
        ndarray, shape (height, width, 3), uint8
            RGB.
        """
        op = self.optics
        R_nb, pos, origin, d = self._rays(eta)
        h = self._cast(origin, d)
        depth_lens = float(origin[2])
        t = h.t
        p = origin.astype(F32)[:, None] + d * t  # (3, N) hit points, NED
        cos_i = np.abs(d[0] * h.normal_n + d[1] * h.normal_e + d[2] * h.normal_d)
        footprint = t / (self.focal_px * np.maximum(cos_i, 0.15))  # a pixel on the surface, m
        albedo = self._albedo(h, p, footprint)

        # Irradiance at every hit, lux: the ambient from above, more on what faces up ...
        share = op.ambient_side + (1 - op.ambient_side) * np.clip(-h.normal_d, 0.0, 1.0)
        E = (op.surface_lux * share) * np.exp(-self._K_d * np.clip(p[2], 0.0, None))
        # ... and each lamp that is on: a cone, the inverse square, the water on the way.
        lamp_lux = None  # before the water's attenuation, lux
        lamp_r = None  # the lamps' mean path, weighted by their light, m
        for on, lamp, cd in zip(lamps, self.config.lamps, self._lamp_cd, strict=False):
            if not on or cd <= 0:
                continue
            src = (pos + R_nb @ np.array(lamp.position)).tolist()
            axis = (R_nb @ np.array(lamp.direction)).tolist()
            lx, ly, lz = src[0] - p[0], src[1] - p[1], src[2] - p[2]  # hit → lamp
            r2 = np.maximum(lx * lx + ly * ly + lz * lz, 1e-4)
            r = np.sqrt(r2)
            cos_alpha = -(lx * axis[0] + ly * axis[1] + lz * axis[2]) / r  # off the lamp axis
            cos_edge, cos_full = math.cos(lamp.half_angle), math.cos(0.6 * lamp.half_angle)
            # Full inside 60 % of the half angle, falling smoothly to zero at the edge.
            cone = np.clip((cos_alpha - cos_edge) / (cos_full - cos_edge), 0.0, 1.0) ** 2
            lambert = np.clip((lx * h.normal_n + ly * h.normal_e + lz * h.normal_d) / r, 0.0, 1.0)
            lux = cd * cone * lambert / r2
            if lamp_lux is None:
                lamp_lux, lamp_r = lux, lux * r
            else:
                lamp_lux, lamp_r = lamp_lux + lux, lamp_r + lux * r
        if lamp_lux is not None:
            # The two lamps sit 0.18 m apart: one attenuation over their mean path (within
            # exp(-c · 0.09 m), 4 % in red, of doing each) halves the cost of the water.
            r = lamp_r / np.maximum(lamp_lux, 1e-12)
            E = E + lamp_lux * np.exp(-self._c * r)

        # Radiance leaving each hit towards the lens, nit (Lambertian: L = ρ E / π).
        L = albedo * E * F32(1 / math.pi)
        surface = h.kind == SURFACE
        if surface.any():
            up = -d[2, surface]  # cosine of the ray's angle from the vertical
            window = np.clip((up - self._cos_snell) / 0.05, 0.0, 1.0)
            sky = op.sky_gain * op.surface_lux / math.pi
            glow0 = np.array(op.water_glow, dtype=F32)[:, None] * (op.surface_lux / math.pi)
            L[:, surface] = window * sky + (1 - window) * 0.5 * glow0  # beyond: a mirror
        # The water between: Beer–Lambert on the way, plus the water's own glow.
        T = np.exp(-self._c * t)
        glow = (np.array(op.water_glow, dtype=F32)[:, None] * op.surface_lux / math.pi
                * np.exp(-self._K_d * depth_lens))
        L = glow + (L - glow) * T  # = L T + glow (1 - T)

        # Sensor: exposure, shoulder and gamma (one table), noise, 8 bits.
        x = np.minimum(L * F32(op.exposure / self._x_max), 1.0)
        value = self._tone[(np.sqrt(x) * 4095).astype(np.int16)]
        start = int(self.rng.integers(65536))
        value += self._noise[start:start + value.size].reshape(value.shape)
        return np.clip(value, 0, 255).astype(np.uint8).T.reshape(self.height, self.width, 3)

    def materials(self, eta) -> np.ndarray:
        """What each pixel sees (WATER, FLOOR, WALL, SURFACE, BOX, CYLINDER), shape
        (height, width): the geometry of :meth:`render` without the light, for tests."""
        _, _, origin, d = self._rays(eta)
        return self._cast(origin, d).kind.reshape(self.height, self.width)


__all__ = ["BOX", "CYLINDER", "FLOOR", "LADDER", "SURFACE", "WALL", "WATER", "Camera",
           "CameraConfig", "LampConfig", "WaterOptics"]
