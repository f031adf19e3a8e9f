"""The controllers' tuning, read from the parameter registry once per registry version.

Each config is an immutable snapshot of one group of ``rovcore/parameters.toml`` (``dec``,
``lq``, ``surface``) in SI units, as :class:`estimator.config.EkfConfig` is the estimator's.
The controllers are built from a config and read nothing else, so a test builds them without
a registry; the onboard node rebuilds the configs when ``ParamRegistry.version`` changes
(:meth:`autopilot.node.Autopilot._configure_controllers`), so a PARAM_SET acts at the next
frame.  A parameter name is read in one place, :meth:`from_params`: a misspelt one fails
there, when the controller is built, not in flight.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from rovcore.params import ParamError

__all__ = ["AXES", "DecConfig", "LqConfig", "RefLimits", "SurfaceConfig", "param_reader"]

AXES = ("D", "TH", "PSI")  #: the LQ's axes, as its parameters end: depth, pitch, yaw


def param_reader(params: Mapping[str, float], config: str) -> Callable[[str], float]:
    """``read(name)``: the value of ``name`` in ``params`` (a registry or a plain mapping);
    raises ParamError naming the parameter and ``config`` if there is none."""

    def read(name: str) -> float:
        try:
            return params[name]
        except KeyError:
            raise ParamError(f"{config}: no parameter {name!r} in the registry") from None

    return read


@dataclass(frozen=True)
class RefLimits:
    """The references' limits (``ref`` group): what :meth:`control.types.References.clamped`
    keeps them within, and how fast the LQ's sticks move them."""

    depth_max_m: float  #: deepest depth reference, m (REF_DEPTH_MAX)
    pitch_max_rad: float  #: largest pitch reference either way, rad (REF_PITCH_MAX, deg)
    rate_max_rad_s: float  #: largest rate reference, and full stick, rad/s (REF_RATE_MAX, deg/s)
    speed_max_m_s: float  #: largest speed reference, and full stick, m/s (REF_SPEED_MAX)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> RefLimits:
        """Snapshot the ``ref`` group.

        Parameters
        ----------
        params : ParamRegistry or mapping of parameter names to values

        Raises
        ------
        ParamError
            If a parameter is missing, naming it.
        """
        p = param_reader(params, cls.__name__)
        return cls(depth_max_m=p("REF_DEPTH_MAX"), pitch_max_rad=math.radians(p("REF_PITCH_MAX")),
                   rate_max_rad_s=math.radians(p("REF_RATE_MAX")),
                   speed_max_m_s=p("REF_SPEED_MAX"))


@dataclass(frozen=True)
class DecConfig:
    """The decentralized controller's gains (``dec`` group, and REF_RATE_MAX).

    Thrust fractions are f = F/F_max, in [-1, 1]; the parameter each field is read from is
    named in its comment.
    """

    pitch_rate_kp: float  #: thrust fraction per rad/s (DEC_PR_KP)
    pitch_rate_ki: float  #: thrust fraction per rad (DEC_PR_KI)
    pitch_rate_kd: float  #: thrust fraction per rad/s² (DEC_PR_KD)
    yaw_rate_kp: float  #: thrust fraction per rad/s (DEC_YR_KP)
    yaw_rate_ki: float  #: thrust fraction per rad (DEC_YR_KI)
    yaw_rate_kd: float  #: thrust fraction per rad/s² (DEC_YR_KD)
    i_limit: float  #: largest integral contribution, thrust fraction (DEC_I_LIMIT)
    pitch_p: float  #: pitch error to pitch-rate reference, 1/s (DEC_PITCH_P)
    yaw_p: float  #: yaw error to yaw-rate reference, 1/s (DEC_YAW_P)
    depth_kp: float  #: thrust fraction per m (DEC_DEPTH_KP)
    depth_use_rate: bool  #: also feed back the depth rate (DEC_DEPTH_USE_DZ)
    depth_kd: float  #: thrust fraction per m/s (DEC_DEPTH_KD)
    depth_ki: float  #: thrust fraction per m s; 0: pure P (DEC_DEPTH_KI)
    heave_deadband: float  #: stick fraction beyond which the depth loop is off (DEC_HEAVE_DB)
    out_tau_s: float  #: the yaw and depth outputs' low-pass, s; 0: off (DEC_OUT_TAU)
    alpha_r: float  #: the rear motors' scale (DEC_ALPHA_R)
    rate_max_rad_s: float  #: the largest rate reference and full stick, rad/s (REF_RATE_MAX)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> DecConfig:
        """Snapshot the ``dec`` group.

        Parameters
        ----------
        params : ParamRegistry or mapping of parameter names to values

        Raises
        ------
        ParamError
            If a parameter is missing, naming it.
        """
        p = param_reader(params, cls.__name__)
        return cls(
            pitch_rate_kp=p("DEC_PR_KP"),
            pitch_rate_ki=p("DEC_PR_KI"),
            pitch_rate_kd=p("DEC_PR_KD"),
            yaw_rate_kp=p("DEC_YR_KP"),
            yaw_rate_ki=p("DEC_YR_KI"),
            yaw_rate_kd=p("DEC_YR_KD"),
            i_limit=p("DEC_I_LIMIT"),
            pitch_p=p("DEC_PITCH_P"),
            yaw_p=p("DEC_YAW_P"),
            depth_kp=p("DEC_DEPTH_KP"),
            depth_use_rate=p("DEC_DEPTH_USE_DZ") > 0.5,
            depth_kd=p("DEC_DEPTH_KD"),
            depth_ki=p("DEC_DEPTH_KI"),
            heave_deadband=p("DEC_HEAVE_DB"),
            out_tau_s=p("DEC_OUT_TAU"),
            alpha_r=p("DEC_ALPHA_R"),
            rate_max_rad_s=math.radians(p("REF_RATE_MAX")),
        )


@dataclass(frozen=True)
class LqConfig:
    """The LQ controller's weights and bounds (``lq`` group).

    The per-axis fields are tuples in the order of :data:`AXES` (depth, pitch, yaw), read from
    ``LQ_<WEIGHT>_D``, ``_TH`` and ``_PSI``; the module docstring of :mod:`control.lq` says
    what each weight does.
    """

    lam1: tuple[float, float, float]  #: weight on η̇², s² (LQ_LAM1_*)
    lam2: tuple[float, float, float]  #: weight on the acceleration squared, s⁴ (LQ_LAM2_*)
    rho: tuple[float, float, float]  #: weight on its rate squared, s⁶; 0: static law (LQ_RHO_*)
    q3: tuple[float, float, float]  #: derivative cross weight, s³, full LQ only (LQ_Q3_*)
    q_int: tuple[float, float, float]  #: weight on the integral state, 1/s² (LQ_QI_*)
    integral_bound: tuple[float, float, float]  #: |error| the integral runs within, m, rad, rad
    full: bool  #: gains from the Riccati equation, else the closed form (LQ_FULL)
    ki_rule: int  #: integral gain rule: 0 K_p/(5 K_d), 1 T_i = 4 T_d (LQ_KI_RULE)
    reversal_hysteresis_codes: float  #: the reversal guard's, codes (LQ_REV_HYST)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> LqConfig:
        """Snapshot the ``lq`` group.

        Parameters
        ----------
        params : ParamRegistry or mapping of parameter names to values

        Raises
        ------
        ParamError
            If a parameter is missing, naming it.
        """
        p = param_reader(params, cls.__name__)

        def per_axis(weight: str) -> tuple[float, float, float]:
            return tuple(p(f"LQ_{weight}_{axis}") for axis in AXES)

        return cls(
            lam1=per_axis("LAM1"),
            lam2=per_axis("LAM2"),
            rho=per_axis("RHO"),
            q3=per_axis("Q3"),
            q_int=per_axis("QI"),
            integral_bound=per_axis("IBND"),
            full=p("LQ_FULL") > 0.5,
            ki_rule=int(p("LQ_KI_RULE")),
            reversal_hysteresis_codes=p("LQ_REV_HYST"),
        )


@dataclass(frozen=True)
class SurfaceConfig:
    """Emergency surfacing's rates and gains (``surface`` group; :mod:`control.surface`)."""

    rate_m_s: float  #: the ascent rate, m/s (SURF_RATE)
    brake_depth_m: float  #: where braking to the floating depth starts, m (SURF_DEPTH)
    pitch_kp: float  #: pitch stiffness, rad/s² per rad (SURF_PITCH_KP)
    pitch_kd: float  #: pitch (and yaw-rate) damping, rad/s² per rad/s (SURF_PITCH_KD)
    rate_k: float  #: heave acceleration per m/s of rate error, 1/s (SURF_RATE_K)
    stop_dz_m: float  #: the motors stop this close to the floating depth, m (SURF_STOP_DZ)
    stop_s: float  #: nearly still this long short of it, it lets go, s (SURF_STOP_S)

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> SurfaceConfig:
        """Snapshot the ``surface`` group.

        Parameters
        ----------
        params : ParamRegistry or mapping of parameter names to values

        Raises
        ------
        ParamError
            If a parameter is missing, naming it.
        """
        p = param_reader(params, cls.__name__)
        return cls(
            rate_m_s=p("SURF_RATE"),
            brake_depth_m=p("SURF_DEPTH"),
            pitch_kp=p("SURF_PITCH_KP"),
            pitch_kd=p("SURF_PITCH_KD"),
            rate_k=p("SURF_RATE_K"),
            stop_dz_m=p("SURF_STOP_DZ"),
            stop_s=p("SURF_STOP_S"),
        )
