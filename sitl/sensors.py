"""Sensor models that produce what the APM board's sensors produce: raw counts.

- MPU-6000 accelerometer (specific force, a real accelerometer's sign: a level
  vehicle at rest reads z = -1 g in the body's z-down frame) and gyro, with
  white noise, a turn-on bias and a bias random walk, quantized at the range set
  in the parameter registry;
- HMC5883L magnetometer: Earth's field at Linköping, noise, a hard-iron offset,
  and a disturbance that grows with the motor currents (docs/vehicle.md, "Magnetometer");
- two pressure sensors, 0-250 kPa → 0.5-4.5 V → 10-bit counts, with the
  dynamic pressure ½ρu² of a forward-facing port and each port's lever arm;
- the leak sensor and the six battery dividers.

Noise is drawn from a seeded numpy Generator in blocks, so a seed gives the same
samples on every run (lockstep determinism) at a small cost per frame.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass

import numpy as np

from rovcore.params import ParamRegistry
from sitl.faults import (
    GLITCH_PROBABILITY,
    VIBRATION_BAND_HZ,
    VIBRATION_GYRO_PER_ACC,
    VIBRATION_HZ,
    Faults,
)

G = 9.81
DEG = math.pi / 180.0


@dataclass(frozen=True)
class SensorConfig:
    """What the simulated hardware is like (the truth, not the estimator's beliefs).

    The defaults are datasheet figures at a 100 Hz sample rate; the scale factors
    and geometry come from the parameter registry (``sensor`` group).
    """

    # MPU-6000 (InvenSense PS-MPU-6000A rev 3.4): noise densities 400 µg/√Hz and
    # 0.005 °/s/√Hz over a 50 Hz bandwidth.
    acc_noise: float = 400e-6 * G * math.sqrt(50.0)  # m/s², 1 σ per sample
    gyro_noise: float = 0.005 * DEG * math.sqrt(50.0)  # rad/s, 1 σ per sample
    acc_bias: float = 0.05  # m/s², 1 σ turn-on bias per axis (after factory trim)
    gyro_bias: float = 0.5 * DEG  # rad/s, 1 σ turn-on bias per axis (uncalibrated)
    gyro_bias_walk: float = 2e-4  # rad/s/√s, bias random walk
    temperature_c: float = 25.0
    # HMC5883L (Honeywell datasheet): 2 mG resolution, so about 0.2 µT of noise.
    mag_noise: float = 0.2  # µT, 1 σ
    hard_iron: tuple[float, float, float] = (4.0, -3.0, 6.0)  # µT, body frame
    # Disturbance per ampere of each motor's current at the magnetometer, µT/A, body frame:
    # the main thruster and its cabling run close to the board, the verticals less so.
    mag_per_amp: tuple[tuple[float, float, float], ...] = (
        (0.30, 0.05, 0.20), (0.05, 0.15, 0.05), (0.08, 0.12, 0.04),
        (0.04, 0.02, 0.15), (0.06, 0.03, 0.12))
    # Earth's field at Linköping (58.41° N, 15.62° E), WMM2025 at epoch 2026: total intensity
    # about 51.4 µT, inclination 72.4°, declination +6.3°; NED components in µT.
    earth_field_ned: tuple[float, float, float] = (15.45, 1.71, 49.0)
    # Pressure channels: 1 count of analog noise on top of quantization.
    pressure_noise_v: float = 0.005  # V, 1 σ
    p_atm: float = 101325.0  # Pa, the day's air pressure at the pool
    leak_dry_v: float = 0.15  # V, leak sensor dry
    leak_wet_v: float = 4.2  # V, leak sensor wet
    adc_noise_v: float = 0.003  # V, 1 σ on leak and battery channels


def _int16(x: float) -> int:
    """Round to the nearest count and saturate like a 16-bit register (builtins cost here)."""
    v = int(x + 32768.5) - 32768  # floor(x + 0.5) for x > -32768
    return 32767 if v > 32767 else (-32768 if v < -32768 else v)


def _clip(v: int, lo: int, hi: int) -> int:
    return hi if v > hi else (lo if v < lo else v)


class _Noise:
    """Standard normal samples from a seeded Generator, handed out one row per frame."""

    def __init__(self, rng: np.random.Generator, width: int, block: int = 2048) -> None:
        self.rng, self.width, self.block = rng, width, block
        self.rows: list[list[float]] = []

    def next(self) -> list[float]:
        if not self.rows:
            self.rows = self.rng.standard_normal((self.block, self.width)).tolist()
            self.rows.reverse()
        return self.rows.pop()


class _BandNoise:
    """Band-limited noise of unit RMS per column: white noise through the band-pass resonator
    x_k = a₁ x_{k-1} + a₂ x_{k-2} + w_k − w_{k-2}, whose poles r·e^{±jω₀} sit at the band's
    centre f₀ with r = e^{-π B / f_s} (a band B wide) and whose zeros at 0 Hz and at Nyquist
    keep the band's ends out. Without the zero at 0 Hz a broad resonator passes so much slow
    noise that the gyro's share of a vibration integrates to an attitude random walk (about
    1°/√s at 8 m/s²), which a loose thruster does not do: its shaking averages out."""

    def __init__(self, noise: _Noise, f0_hz: float, band_hz: float, fs_hz: float) -> None:
        self.noise = noise
        r = math.exp(-math.pi * band_hz / fs_hz)
        a1, a2 = 2.0 * r * math.cos(2.0 * math.pi * f0_hz / fs_hz), -r * r
        self.a1, self.a2 = a1, a2
        # The stationary variance for unit white noise: the impulse response's energy (it has
        # decayed below 1e-12 of its start by then: r < 0.9 for any band over 3 Hz at 100 Hz).
        h1 = h2 = 0.0
        energy = 0.0
        for k in range(2000):
            h = a1 * h1 + a2 * h2 + (k == 0) - (k == 2)
            h2, h1 = h1, h
            energy += h * h
        self.gain = 1.0 / math.sqrt(energy)
        self.x1 = [0.0] * noise.width
        self.x2 = [0.0] * noise.width
        self.w1 = [0.0] * noise.width
        self.w2 = [0.0] * noise.width

    def next(self) -> list[float]:
        w, a1, a2 = self.noise.next(), self.a1, self.a2
        x1, x2, w1, w2 = self.x1, self.x2, self.w1, self.w2
        out = []
        for i, wi in enumerate(w):
            x = a1 * x1[i] + a2 * x2[i] + wi - w2[i]
            x2[i], x1[i] = x1[i], x
            w2[i], w1[i] = w1[i], wi
            out.append(x * self.gain)
        return out


#: |n| of a standard normal sample beyond which a ``pressure_glitch`` sample is off
_GLITCH_Z = statistics.NormalDist().inv_cdf(1.0 - GLITCH_PROBABILITY / 2.0)


class Sensors:
    """Turns the plant's truth into the board's raw counts.

    Parameters
    ----------
    params : ParamRegistry
        Scales and geometry (``sensor`` group).
    config : SensorConfig
        Noise, biases, fields.
    rng : numpy.random.Generator
        Seeded noise source.
    """

    N_NOISE = 9 + 2 + 1 + 6  # imu axes, pressure, leak, battery

    def __init__(self, params: ParamRegistry, config: SensorConfig,
                 rng: np.random.Generator) -> None:
        self.c = config
        self.noise = _Noise(rng, self.N_NOISE)
        self._walk = _Noise(rng, 3)
        self.acc_bias = (rng.standard_normal(3) * config.acc_bias).tolist()
        self.gyro_bias = (rng.standard_normal(3) * config.gyro_bias).tolist()
        # The hardware does not change when someone edits a parameter: read them once.
        p = params
        self.acc_lsb = p["IMU_ACC_LSB_G"] / G  # counts per m/s²
        self.gyro_lsb = p["IMU_GYR_LSB_DPS"] / DEG  # counts per rad/s
        self.mag_lsb = p["MAG_LSB_UT"]  # counts per µT
        self.adc_per_volt = 1023.0 / p["ADC_VREF"]
        self.ports = ((p["PRESS0_X"], p["PRESS0_Z"]), (p["PRESS1_X"], p["PRESS1_Z"]))
        self.rho = p["WATER_RHO"]
        self.press_v0 = p["PRESS_V_ZERO"]
        self.press_v_per_pa = (p["PRESS_V_FULL"] - p["PRESS_V_ZERO"]) / p["PRESS_P_FULL"]
        self.battery_divider = p["BATT_DIVIDER"]
        self._last_pressure = [0, 0]
        # The faults draw from a stream of their own, jumped far ahead of the sensors' (the
        # jump leaves ``rng`` as it was): a seed gives the same fault-free samples as before
        # any of these faults existed, and the same faulted ones every run.
        try:
            fault_rng = np.random.Generator(rng.bit_generator.jumped())
        except AttributeError:  # a bit generator that cannot jump: a fixed stream
            fault_rng = np.random.default_rng(0)
        self._fault_noise = _Noise(fault_rng, 3 + 2)  # saturation signs, pressure glitches
        self._vibration_noise = _Noise(fault_rng, 6)
        self._vibration: _BandNoise | None = None  # made at the first vibration (needs dt)

    # ---- IMU ------------------------------------------------------------------------------

    def imu(self, f_body, omega, R_nb, motor_amps, dt: float, faults: Faults
            ) -> tuple[list[int], list[int], list[int], int]:
        """Raw accelerometer, gyro and magnetometer counts (body axes) and temperature.

        Parameters
        ----------
        f_body : sequence of 3 float
            Specific force at the IMU, m/s² (a − g in body axes).
        omega : sequence of 3 float
            Body rates, rad/s.
        R_nb : sequence of 9 float
            Body-to-NED rotation, row major.
        motor_amps : sequence of 5 float
            Motor currents, A (for the magnetic disturbance).
        dt : float
            Time since the last sample, s (for the bias random walk).
        faults : Faults

        Returns
        -------
        acc, gyro, mag : list of 3 int
            RAW_IMU counts (int16; the magnetometer saturates at ±2047 like the HMC5883L).
        temperature : int
            cdegC.
        """
        n = self.noise.next()
        c = self.c
        walk = self._walk.next()
        s = c.gyro_bias_walk * math.sqrt(dt)
        gb = self.gyro_bias
        gb[0] += s * walk[0]
        gb[1] += s * walk[1]
        gb[2] += s * walk[2]
        ab, an, gn = self.acc_bias, c.acc_noise, c.gyro_noise
        spike = faults.get("acc_spike") if faults.active else None
        sp = spike.value if spike else 0.0
        a_lsb, g_lsb = self.acc_lsb, self.gyro_lsb
        if faults.active and ("acc_saturation" in faults.active or "vibration" in faults.active):
            f, w = self._shaken(f_body, omega, n, sp, dt, faults)
            acc = [_int16(f[i] * a_lsb) for i in range(3)]  # clips at the full scale
            gyro = [_int16(w[i] * g_lsb) for i in range(3)]
        else:
            acc = [_int16((f_body[i] + ab[i] + an * n[i] + (sp if n[i] > 0 else -sp)) * a_lsb)
                   for i in range(3)]
            gyro = [_int16((omega[i] + gb[i] + gn * n[3 + i]) * g_lsb) for i in range(3)]

        # Earth's field in body axes (R_nb^T b_n), the motors' disturbance, a burst fault.
        bn, be, bd = c.earth_field_ned
        fx = R_nb[0] * bn + R_nb[3] * be + R_nb[6] * bd
        fy = R_nb[1] * bn + R_nb[4] * be + R_nb[7] * bd
        fz = R_nb[2] * bn + R_nb[5] * be + R_nb[8] * bd
        for amps, (kx, ky, kz) in zip(motor_amps, c.mag_per_amp, strict=True):
            a = abs(amps)
            fx += kx * a
            fy += ky * a
            fz += kz * a
        burst = faults.get("mag_burst") if faults.active else None
        if burst:
            fx += burst.value * 0.8
            fz += burst.value * 0.6
        hx, hy, hz = c.hard_iron
        m_lsb, mn = self.mag_lsb, c.mag_noise
        mag = [_clip(_int16((fx + hx + mn * n[6]) * m_lsb), -2047, 2047),
               _clip(_int16((fy + hy + mn * n[7]) * m_lsb), -2047, 2047),
               _clip(_int16((fz + hz + mn * n[8]) * m_lsb), -2047, 2047)]
        return acc, gyro, mag, int(round(c.temperature_c * 100))

    def _shaken(self, f_body, omega, n, spike: float, dt: float, faults: Faults
                ) -> tuple[list[float], list[float]]:
        """What the IMU reads under ``acc_saturation`` or ``vibration`` (the faults' module
        docstring): specific force (m/s²) and rates (rad/s) before quantization."""
        c, ab, gb = self.c, self.acc_bias, self.gyro_bias
        f = [f_body[i] + ab[i] + c.acc_noise * n[i] + (spike if n[i] > 0 else -spike)
             for i in range(3)]
        w = [omega[i] + gb[i] + c.gyro_noise * n[3 + i] for i in range(3)]
        vib = faults.get("vibration")
        if vib is not None:
            if self._vibration is None:
                self._vibration = _BandNoise(self._vibration_noise, VIBRATION_HZ,
                                             VIBRATION_BAND_HZ, 1.0 / dt)
            v = self._vibration.next()
            a_rms, g_rms = vib.value, vib.value * VIBRATION_GYRO_PER_ACC
            for i in range(3):
                f[i] += a_rms * v[i]
                w[i] += g_rms * v[3 + i]
        sat = faults.get("acc_saturation")
        if sat is not None:
            signs, shake = self._fault_noise.next(), sat.value * G
            for i in range(3):
                f[i] += shake if signs[i] > 0 else -shake
        return f, w

    # ---- analog channels -----------------------------------------------------------------

    def _adc(self, volts: float) -> int:
        return _clip(_int16(volts * self.adc_per_volt), 0, 1023)

    def pressure_pa(self, depth_m: float, R_nb, u_rel: float, channel: int) -> float:
        """Absolute pressure at pressure port ``channel``, Pa (no noise).

        Hydrostatic at the port's depth (its lever arm rotated by the attitude) plus
        the dynamic pressure ½ρu² of a forward-facing port when moving forward.
        """
        x, z = self.ports[channel]
        port_depth = depth_m + R_nb[6] * x + R_nb[8] * z
        if port_depth <= 0:
            return self.c.p_atm
        dynamic = 0.5 * self.rho * u_rel * u_rel if u_rel > 0 else 0.0
        return self.c.p_atm + self.rho * G * port_depth + dynamic

    def analog(self, depth_m: float, R_nb, u_rel: float, pack_volts, faults: Faults
               ) -> tuple[list[int], int, list[int]]:
        """ADC counts: two pressure channels, the leak sensor, six battery dividers."""
        n = self.noise.next()
        c = self.c
        adc = self._adc
        v0, k = self.press_v0, self.press_v_per_pa
        pressure = [adc(v0 + k * self.pressure_pa(depth_m, R_nb, u_rel, ch)
                        + c.pressure_noise_v * n[9 + ch]) for ch in (0, 1)]
        if faults.active:
            glitch = faults.get("pressure_glitch")
            if glitch and glitch.index in (0, 1):
                z = self._fault_noise.next()[3]
                if abs(z) > _GLITCH_Z:  # off by ±value kPa, in counts
                    off = glitch.value * 1000.0 * k * self.adc_per_volt
                    ch = glitch.index
                    pressure[ch] = _clip(_int16(pressure[ch] + (off if z > 0 else -off)),
                                         0, 1023)
            stuck, open_wire = faults.get("pressure_stuck"), faults.get("pressure_open")
            if stuck and stuck.index in (0, 1):
                pressure[stuck.index] = self._last_pressure[stuck.index]
            if open_wire and open_wire.index in (0, 1):
                pressure[open_wire.index] = 0
        self._last_pressure = pressure
        leak_v = c.leak_wet_v if faults.active and faults.get("leak") else c.leak_dry_v
        leak = adc(leak_v + c.adc_noise_v * n[11])
        d = 1.0 / self.battery_divider
        battery = [adc(v * d + c.adc_noise_v * n[12 + i]) for i, v in enumerate(pack_volts)]
        return pressure, leak, battery
