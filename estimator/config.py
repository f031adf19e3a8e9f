"""The estimator's tuning, read from the parameter registry (``estimator`` and ``sensor`` groups).

:class:`EkfConfig` is an immutable snapshot of one registry version in SI units; the filter
rebuilds it when ``ParamRegistry.version`` changes, so a parameter set from the ground station
takes effect at the next frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rovcore.params import ParamRegistry

__all__ = ["EkfConfig", "PORTS"]

#: Indices of the two pressure ports (``ROV_BOARD_ANALOG.pressure[i]``).
PORTS = (0, 1)


@dataclass(frozen=True)
class EkfConfig:
    """Everything the EKF needs besides the counts-to-SI scales, in SI units.

    Build it with :meth:`from_params`. Field names follow the registry's (``EKF_*``)
    in lower case; see ``rovcore/parameters.toml`` for the meaning of each.
    """

    g: float  #: gravity, m/s²
    rho: float  #: water density, kg/m³ (WATER_RHO)
    port_xyz: tuple[tuple[float, float, float], ...]  #: pressure port positions from the CG, m
    port_kdyn: tuple[float, ...]  #: share of ½ρu² each port reads
    port_used: tuple[bool, ...]  #: EKF_PRESS_USE, per port
    p_atm: float  #: Pa
    patm_n: int  #: frames of the start-up surface calibration (0 = none)
    gyr_nse: float  #: rad/s per sample
    ang_acc_sd: float  #: rad/s², the rate states' white angular acceleration
    gbias_rw: float  #: rad/s/√s
    abias_rw: float  #: m/s²/√s
    accx_nse: float  #: m/s²
    accy_nse: float  #: m/s²
    acc_turn_k: float  #: m (extra x noise = k r²)
    sway_xp: float  #: m
    surge_sd: float  #: m/s², without the thrust
    surge_res_sd: float  #: m/s², what the surge equation misses, with the thrust
    surge_tau: float  #: s
    surge_rw: float  #: m/s/√s
    surge_leak: float  #: s (0: none)
    vert_nse: float  #: m/s² per sample
    mag_nse: float  #: rad per sample
    press_nse: float  #: Pa per sample
    eps_a: float  #: m/s²
    eps_m: float  #: µT
    eps_dip: float  #: rad
    chi_acc: float
    chi_mag: float
    chi_press: float
    acc_rej_s: float  #: s
    yaw_rst_s: float  #: s
    mag_b: float  #: µT
    mag_incl: float  #: rad
    mag_decl: float  #: rad
    p0_tilt: float  #: rad
    p0_yaw: float  #: rad
    p0_gbias: float  #: rad/s
    p0_abias: float  #: m/s²
    p0_surge: float  #: m/s
    version: int = -1

    @classmethod
    def from_params(cls, params: ParamRegistry, g: float) -> EkfConfig:
        """Snapshot the registry's ``estimator`` (and pressure-port geometry) values.

        Parameters
        ----------
        params : ParamRegistry
        g : float
            Gravity, m/s² (from the vehicle description).
        """
        p = params
        use = int(round(p["EKF_PRESS_USE"]))
        return cls(
            g=g,
            rho=p["WATER_RHO"],
            port_xyz=((p["PRESS0_X"], 0.0, p["PRESS0_Z"]), (p["PRESS1_X"], 0.0, p["PRESS1_Z"])),
            port_kdyn=(p["EKF_P0_KDYN"], p["EKF_P1_KDYN"]),
            port_used=(bool(use & 1), bool(use & 2)),
            p_atm=p["EKF_P_ATM"],
            patm_n=int(round(p["EKF_PATM_N"])),
            gyr_nse=p["EKF_GYR_NSE"],
            ang_acc_sd=p["EKF_ANG_ACC_SD"],
            gbias_rw=p["EKF_GBIAS_RW"],
            abias_rw=p["EKF_ABIAS_RW"],
            accx_nse=p["EKF_ACCX_NSE"],
            accy_nse=p["EKF_ACCY_NSE"],
            acc_turn_k=p["EKF_ACC_TURN_K"],
            sway_xp=p["EKF_SWAY_XP"],
            surge_sd=p["EKF_SURGE_SD"],
            surge_res_sd=p["EKF_SURGE_RES_SD"],
            surge_tau=p["EKF_SURGE_TAU"],
            surge_rw=p["EKF_SURGE_RW"],
            surge_leak=p["EKF_SURGE_LEAK"],
            vert_nse=p["EKF_VERT_NSE"],
            mag_nse=p["EKF_MAG_NSE"],
            press_nse=p["EKF_PRESS_NSE"],
            eps_a=p["EKF_EPS_A"],
            eps_m=p["EKF_EPS_M"],
            eps_dip=p["EKF_EPS_DIP"],
            chi_acc=p["EKF_CHI_ACC"],
            chi_mag=p["EKF_CHI_MAG"],
            chi_press=p["EKF_CHI_PRESS"],
            acc_rej_s=p["EKF_ACC_REJ_S"],
            yaw_rst_s=p["EKF_YAW_RST_S"],
            mag_b=p["EKF_MAG_B"],
            mag_incl=p["EKF_MAG_INCL"],
            mag_decl=p["EKF_MAG_DECL"],
            p0_tilt=p["EKF_P0_TILT"],
            p0_yaw=p["EKF_P0_YAW"],
            p0_gbias=p["EKF_P0_GBIAS"],
            p0_abias=p["EKF_P0_ABIAS"],
            p0_surge=p["EKF_P0_SURGE"],
            version=p.version,
        )

    @property
    def mag_field_ned(self) -> tuple[float, float, float]:
        """The Earth field these parameters describe, NED, µT."""
        h = self.mag_b * math.cos(self.mag_incl)
        return (h * math.cos(self.mag_decl), h * math.sin(self.mag_decl),
                self.mag_b * math.sin(self.mag_incl))
