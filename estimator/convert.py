"""Board counts to SI units, with the calibration from the parameter registry, in one place.

The board (and the SITL) sends what its sensors produce (``RAW_IMU`` and ``ROV_BOARD_ANALOG``):

- accelerometer counts, ``IMU_ACC_LSB_G`` per g, specific force in the body frame (x forward,
  y starboard, z down; level at rest reads z = -g);
- gyro counts, ``IMU_GYR_LSB_DPS`` per deg/s;
- magnetometer counts, ``MAG_LSB_UT`` per µT (HMC5883L: 12-bit, saturates at ±2047 and reports
  -4096 on overflow);
- two 10-bit ADC pressure channels: volts = counts / 1023 * ``ADC_VREF``, and the sensor gives
  ``PRESS_V_ZERO`` V at 0 Pa to ``PRESS_V_FULL`` V at ``PRESS_P_FULL`` Pa absolute;
- the battery packs' ADC channels behind a divider: pack volts = counts * ``ADC_VREF`` / 1023 *
  ``BATT_DIVIDER``; the packs feed the motor bus through diodes, so the bus is the highest;
- the leak sensor's ADC channel: the hull is wet above ``LEAK_V_WET`` V.

The calibrations of the ``estimator`` group are applied on top:
``a = (a_raw - EKF_ACC_B) * EKF_ACC_S``, ``w = (w_raw - EKF_GYR_B) * EKF_GYR_S`` per axis, and
``m = S_soft (m_raw - h_hard)`` with the symmetric soft-iron matrix ``EKF_MAG_S**``.

The magnetometer stays in µT (not T): the estimator only uses the field's direction and its
magnitude against ``EKF_MAG_B``, and µT is what the offline file format and the gates use.

Counts at a sensor's rails (saturated int16, the magnetometer's ±2047 / -4096, ADC 0 or 1023)
come out as NaN, which the estimator counts as a rejected sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rovcore.params import ParamRegistry

__all__ = ["CountsConverter", "G_DEFAULT", "bus_of_packs"]

#: Gravity used when no vehicle file is at hand, m/s² (rovcore/vehicle.toml says the same).
G_DEFAULT = 9.81
_DEG = math.pi / 180.0
_NAN = math.nan

_INT16_RAIL = 32767  # |counts| >= this: the MPU-6000 register is saturated
_MAG_RAIL = 2047  # HMC5883L data range is -2048..2047; -4096 flags an overflow
_ADC_MAX = 1023
N_MOTORS = 5  #: motors with a compass-interference entry (EKF_MOT1_* .. EKF_MOT5_*)


@dataclass(frozen=True)
class CountsConverter:
    """Counts → SI with one registry version's scales and calibrations.

    Build it with :meth:`from_params`; it is immutable, so a new one is made when
    the registry's ``version`` changes.

    Attributes
    ----------
    g : float
        Gravity, m/s² (used for the accelerometer's counts per g).
    version : int
        The registry version it was built from.
    """

    g: float
    acc_k: tuple[float, float, float]  # m/s² per count, scale factor included
    acc_b: tuple[float, float, float]  # m/s², subtracted before the scale factor
    acc_s: tuple[float, float, float]
    gyr_k: tuple[float, float, float]  # rad/s per count
    gyr_b: tuple[float, float, float]
    gyr_s: tuple[float, float, float]
    mag_k: float  # µT per count
    mag_hard: tuple[float, float, float]  # µT
    mag_soft: tuple[tuple[float, float, float], ...]  # 3x3, row major
    mag_motor: tuple[tuple[float, float, float], ...]  # µT at full effort, per motor
    pa_per_count: float
    pa_offset: float  # Pa at 0 counts
    volts_per_count: float  # V per ADC count (ADC_VREF / 1023)
    pack_v_per_count: float  # battery pack V per ADC count, the divider included
    leak_v_wet: float  # V: the leak channel reads wet above this
    version: int = -1

    @property
    def mag_motor_on(self) -> bool:
        """Whether any motor-interference offset is set (else there is nothing to remove)."""
        return self._motor_on

    def __post_init__(self) -> None:
        object.__setattr__(self, "_motor_on", any(any(r) for r in self.mag_motor))

    @classmethod
    def from_params(cls, params: ParamRegistry, g: float = G_DEFAULT) -> CountsConverter:
        """Read the ``sensor`` scales and the ``estimator`` calibrations from ``params``.

        The analog channels' scales too: ``ADC_VREF``, ``BATT_DIVIDER`` and ``LEAK_V_WET``.

        Parameters
        ----------
        params : ParamRegistry
        g : float
            Gravity, m/s².
        """
        p = params
        acc_lsb = p["IMU_ACC_LSB_G"] / g  # counts per m/s²
        gyr_lsb = p["IMU_GYR_LSB_DPS"] / _DEG  # counts per rad/s
        acc_s = (p["EKF_ACC_SX"], p["EKF_ACC_SY"], p["EKF_ACC_SZ"])
        gyr_s = (p["EKF_GYR_SX"], p["EKF_GYR_SY"], p["EKF_GYR_SZ"])
        sxy, sxz, syz = p["EKF_MAG_SXY"], p["EKF_MAG_SXZ"], p["EKF_MAG_SYZ"]
        soft = ((p["EKF_MAG_SXX"], sxy, sxz), (sxy, p["EKF_MAG_SYY"], syz),
                (sxz, syz, p["EKF_MAG_SZZ"]))
        volts_per_count = p["ADC_VREF"] / 1023.0
        pa_per_volt = p["PRESS_P_FULL"] / (p["PRESS_V_FULL"] - p["PRESS_V_ZERO"])
        return cls(
            g=g,
            acc_k=(1.0 / acc_lsb,) * 3,
            acc_b=(p["EKF_ACC_BX"], p["EKF_ACC_BY"], p["EKF_ACC_BZ"]),
            acc_s=acc_s,
            gyr_k=(1.0 / gyr_lsb,) * 3,
            gyr_b=(p["EKF_GYR_BX"], p["EKF_GYR_BY"], p["EKF_GYR_BZ"]),
            gyr_s=gyr_s,
            mag_k=1.0 / p["MAG_LSB_UT"],
            mag_hard=(p["EKF_MAG_HX"], p["EKF_MAG_HY"], p["EKF_MAG_HZ"]),
            mag_soft=soft,
            mag_motor=tuple((p[f"EKF_MOT{n}_X"], p[f"EKF_MOT{n}_Y"], p[f"EKF_MOT{n}_Z"])
                            for n in range(1, N_MOTORS + 1)),
            pa_per_count=volts_per_count * pa_per_volt,
            pa_offset=-p["PRESS_V_ZERO"] * pa_per_volt,
            volts_per_count=volts_per_count,
            pack_v_per_count=volts_per_count * p["BATT_DIVIDER"],
            leak_v_wet=p["LEAK_V_WET"],
            version=p.version,
        )

    # The methods below run every frame: plain float arithmetic, no numpy (cheaper at size 3).

    def acc(self, counts) -> tuple[float, float, float]:
        """Specific force in the body frame, m/s², from 3 accelerometer counts.

        Saturated axes (|counts| ≥ 32767) give NaN.
        """
        return _scale3(counts, self.acc_k, self.acc_b, self.acc_s)

    def gyro(self, counts) -> tuple[float, float, float]:
        """Body rates, rad/s, from 3 gyro counts; saturated axes give NaN."""
        return _scale3(counts, self.gyr_k, self.gyr_b, self.gyr_s)

    def mag(self, counts, motor_effort=None) -> tuple[float, float, float]:
        """Magnetic field in the body frame, µT, hard and soft iron removed.

        Any axis at the HMC5883L's rails (≥ 2047 in magnitude, or its -4096 overflow code)
        makes the whole vector NaN: the direction is then unknown. With ``motor_effort`` (per
        motor, :attr:`rovcore.model.Motors.effort`) the motors' interference is removed too:
        Σ_n e_n ``EKF_MOTn_*``, before the soft iron, like the hard iron.
        """
        cx, cy, cz = counts
        if abs(cx) >= _MAG_RAIL or abs(cy) >= _MAG_RAIL or abs(cz) >= _MAG_RAIL:
            return (_NAN, _NAN, _NAN)
        k, (hx, hy, hz) = self.mag_k, self.mag_hard
        if motor_effort is not None and self.mag_motor_on:
            for e, (mx, my, mz) in zip(motor_effort, self.mag_motor, strict=False):
                hx += e * mx
                hy += e * my
                hz += e * mz
        x, y, z = cx * k - hx, cy * k - hy, cz * k - hz
        (a, b, c), (d, e, f), (g, h, i) = self.mag_soft
        return (a * x + b * y + c * z, d * x + e * y + f * z, g * x + h * y + i * z)

    def mag_raw(self, counts) -> tuple[float, float, float]:
        """Magnetic field in the body frame, µT, as the sensor gives it: no hard or soft iron
        removed (what a compass calibration fits). NaN at the rails, as :meth:`mag`."""
        cx, cy, cz = counts
        if abs(cx) >= _MAG_RAIL or abs(cy) >= _MAG_RAIL or abs(cz) >= _MAG_RAIL:
            return (_NAN, _NAN, _NAN)
        k = self.mag_k
        return (cx * k, cy * k, cz * k)

    def pressure(self, counts) -> tuple[float, ...]:
        """Absolute pressure at each port, Pa, from its ADC counts.

        0 and 1023 (an open wire, a short or a saturated sensor) give NaN.
        """
        k, o = self.pa_per_count, self.pa_offset
        if len(counts) == 2:
            c0, c1 = counts
            return (_NAN if not 0 < c0 < _ADC_MAX else o + c0 * k,
                    _NAN if not 0 < c1 < _ADC_MAX else o + c1 * k)
        return tuple(_NAN if not 0 < c < _ADC_MAX else o + c * k for c in counts)

    def battery(self, counts) -> tuple[float, ...]:
        """Each battery pack's voltage, V, from its ADC counts (``ROV_BOARD_ANALOG.battery``).

        Parameters
        ----------
        counts : sequence of int
            ADC counts, one per pack.

        Returns
        -------
        tuple of float
            count * (``ADC_VREF`` / 1023 * ``BATT_DIVIDER``) per pack, V: plain floats, in
            that order of operations (the autopilot's, so its numbers stay the same bits).
        """
        k = self.pack_v_per_count
        return tuple([c * k for c in counts])

    def bus_volts(self, counts) -> float:
        """The motor bus voltage, V: the highest pack (they feed the bus through diodes).

        Parameters
        ----------
        counts : sequence of int
            The packs' ADC counts, as for :meth:`battery`.

        Returns
        -------
        float
            V; NaN for an empty sequence (no battery measured).
        """
        return bus_of_packs(self.battery(counts))

    def leak_wet(self, count) -> bool:
        """Whether the leak sensor reads wet: count * (``ADC_VREF`` / 1023) > ``LEAK_V_WET`` V.

        Parameters
        ----------
        count : int
            The leak channel's ADC count (``ROV_BOARD_ANALOG.leak``).

        Returns
        -------
        bool
            True when the channel's voltage is above ``LEAK_V_WET``.
        """
        return count * self.volts_per_count > self.leak_v_wet


def bus_of_packs(packs) -> float:
    """The motor bus voltage of pack voltages, V: the highest (the packs feed the bus through
    diodes); NaN when there are none."""
    return max(packs) if packs else _NAN


def _scale3(counts, k, b, s) -> tuple[float, float, float]:
    """(counts * k - b) * s per axis; NaN for a saturated axis (|counts| ≥ 32767)."""
    cx, cy, cz = counts
    return (_NAN if not -_INT16_RAIL < cx < _INT16_RAIL else (cx * k[0] - b[0]) * s[0],
            _NAN if not -_INT16_RAIL < cy < _INT16_RAIL else (cy * k[1] - b[1]) * s[1],
            _NAN if not -_INT16_RAIL < cz < _INT16_RAIL else (cz * k[2] - b[2]) * s[2])
