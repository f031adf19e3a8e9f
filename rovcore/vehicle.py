"""The vehicle description: rigid-body, hydrodynamic and thruster parameters.

The numbers live in one data file, ``rovcore/vehicle.toml``, with a source or derivation beside
each of them. :meth:`Vehicle.load` reads that file (or another one in the same layout) into a
frozen :class:`Vehicle`; :mod:`rovcore.model` turns a ``Vehicle`` into Fossen's matrices.

Conventions: SI units; body frame x forward, y starboard, z down, origin at the centre of gravity.
Hydrodynamic derivatives use Fossen's (2011) signs: added-mass and damping derivatives are negative
numbers, M_A = -diag(X_udot, ..., N_rdot), D(nu) = -diag(X_u, ...) - diag(X_uu|u|, ...).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rovcore import UserError

__all__ = ["DOF_NAMES", "Vehicle", "VehicleFileError", "DEFAULT_VEHICLE_FILE"]

DEFAULT_VEHICLE_FILE = Path(__file__).with_name("vehicle.toml")

#: Order of the six degrees of freedom in every 6-vector (nu, tau, coefficient arrays).
DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")

# TOML key names of the per-DOF coefficients, in DOF order.
_ADDED_MASS_KEYS = ("X_udot", "Y_vdot", "Z_wdot", "K_pdot", "M_qdot", "N_rdot")
_LINEAR_KEYS = ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r")
_QUADRATIC_KEYS = ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr")


def read_vehicle_file(path: str | Path | None = None) -> tuple[Path, dict[str, Any]]:
    """The vehicle file at ``path`` (default: the packaged ``rovcore/vehicle.toml``), parsed:
    (its path, its tables), for :meth:`Vehicle.load` and the simulator's sensors' sections.

    Raises
    ------
    VehicleFileError
        If the file cannot be read or is not TOML, in one line naming the file.
    """
    file = Path(path) if path is not None else DEFAULT_VEHICLE_FILE
    try:
        with open(file, "rb") as stream:
            return file, tomllib.load(stream)
    except OSError as exc:
        raise VehicleFileError(f"{file}: cannot read vehicle file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise VehicleFileError(f"{file}: not valid TOML: {exc}") from None


class VehicleFileError(ValueError, UserError):
    """A vehicle file is missing, unreadable, or has a missing or invalid entry (the user's
    to fix: ``rov`` prints it as one line)."""


def _frozen_array(values: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    # A frozen dataclass does not stop in-place writes into its arrays; read-only arrays do.
    array = np.array(values, dtype=float)
    if shape is not None:
        array = array.reshape(shape)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class Vehicle:
    """Parameters of the vehicle, as read from a vehicle file.

    Coefficient arrays are in DOF order (surge, sway, heave, roll, pitch, yaw) and read-only.

    Attributes
    ----------
    rho : float
        Water density, kg/m^3.
    g : float
        Gravitational acceleration, m/s^2.
    length, diameter : float
        Hull length and diameter, m.
    volume : float
        Displaced volume V, m^3.
    m : float
        Mass, kg.
    inertia : ndarray, shape (3,)
        Principal moments of inertia (Ix, Iy, Iz) about the CG, kg m^2.
    r_b : ndarray, shape (3,)
        Centre of buoyancy relative to the CG in the body frame, m (z_b < 0: CB above CG).
    added_mass : ndarray, shape (6,)
        (X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot), Fossen's signs (<= 0); kg and kg m^2.
    linear_damping : ndarray, shape (6,)
        (X_u, Y_v, Z_w, K_p, M_q, N_r), <= 0; kg/s and kg m^2/s.
    quadratic_damping : ndarray, shape (6,)
        (X_uu, Y_vv, Z_ww, K_pp, M_qq, N_rr) (Fossen's X_|u|u ...), <= 0; kg/m and kg m^2.
    thruster_names : tuple of str
        Thruster names in command order, e.g. ("T", "yf", "yr", "zf", "zr").
    thruster_r : ndarray, shape (n, 3)
        Thruster positions relative to the CG, body frame, m.
    thruster_dir : ndarray, shape (n, 3)
        Unit thrust directions for positive voltage, body frame.
    thruster_C : ndarray, shape (n,)
        Thrust coefficients C in F = C u|u|, N/V^2.
    C_Mt : float
        Reaction-torque coefficient of the main thruster, K = C_Mt u|u| about its axis, N m/V^2.
    reaction_thruster : int
        Index of the thruster whose reaction torque is modelled.
    v_bus : float
        Nominal motor bus voltage, V.
    code_min, code_max, code_stop : int
        Motor driver code range and the stop code.
    deadband_codes : int
        Codes within ``code_stop +- deadband_codes`` give no thrust.
    time_constant : float
        First-order motor lag, s.
    source : str
        Where the parameters came from (file path, and a note if perturbed).
    """

    rho: float
    g: float
    length: float
    diameter: float
    volume: float
    m: float
    inertia: np.ndarray
    r_b: np.ndarray
    added_mass: np.ndarray
    linear_damping: np.ndarray
    quadratic_damping: np.ndarray
    thruster_names: tuple[str, ...]
    thruster_r: np.ndarray
    thruster_dir: np.ndarray
    thruster_C: np.ndarray
    C_Mt: float
    reaction_thruster: int
    v_bus: float
    code_min: int
    code_max: int
    code_stop: int
    deadband_codes: int
    time_constant: float
    source: str = "<memory>"

    def __post_init__(self) -> None:
        n = len(self.thruster_names)
        for name, shape in (
            ("inertia", (3,)),
            ("r_b", (3,)),
            ("added_mass", (6,)),
            ("linear_damping", (6,)),
            ("quadratic_damping", (6,)),
            ("thruster_r", (n, 3)),
            ("thruster_dir", (n, 3)),
            ("thruster_C", (n,)),
        ):
            object.__setattr__(self, name, _frozen_array(getattr(self, name), shape))
        object.__setattr__(self, "thruster_names", tuple(self.thruster_names))

    # --- derived quantities -------------------------------------------------------------------

    @property
    def W(self) -> float:
        """Weight W = m g, N."""
        return self.m * self.g

    @property
    def B(self) -> float:
        """Buoyancy B = rho g V when fully submerged, N."""
        return self.rho * self.g * self.volume

    @property
    def I_g(self) -> np.ndarray:
        """Inertia matrix about the CG, diag(Ix, Iy, Iz), kg m^2 (a new array)."""
        return np.diag(self.inertia)

    @property
    def n_thrusters(self) -> int:
        """Number of thrusters."""
        return len(self.thruster_names)

    def thruster_index(self, name: str) -> int:
        """Index of the thruster called `name` in command order (ValueError if unknown)."""
        try:
            return self.thruster_names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown thruster {name!r}; this vehicle has {', '.join(self.thruster_names)}"
            ) from None

    # --- construction -------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | Path | None = None) -> Vehicle:
        """Read a vehicle file.

        Parameters
        ----------
        path : str or Path, optional
            The TOML file; default: the packaged ``rovcore/vehicle.toml``.

        Returns
        -------
        Vehicle

        Raises
        ------
        VehicleFileError
            If the file cannot be read, is not TOML, or has a missing or invalid entry; the
            one-line message names the file and the key.
        """
        file, document = read_vehicle_file(path)
        return cls.from_dict(document, source=str(file))

    @classmethod
    def from_dict(cls, document: dict[str, Any], source: str = "<dict>") -> Vehicle:
        """Build a Vehicle from a parsed vehicle document (the layout of ``vehicle.toml``).

        Parameters
        ----------
        document : dict
            Nested tables as returned by ``tomllib``.
        source : str
            Name used in error messages and kept in :attr:`source`.

        Raises
        ------
        VehicleFileError
            If an entry is missing or invalid, or the vehicle would not float (W ≥ B).
        """
        read = _Reader(document, source)
        positive = read.positive
        thrusters = read.table_list("propulsion.thrusters")
        names: list[str] = []
        positions, directions, coefficients = [], [], []
        for i, _ in enumerate(thrusters):
            key = f"propulsion.thrusters[{i}]"
            name = read.string(f"{key}.name")
            if name in names:
                raise read.error(f"{key}.name", f"duplicate thruster name {name!r}")
            names.append(name)
            positions.append(read.vector(f"{key}.r", 3))
            direction = read.vector(f"{key}.direction", 3)
            if abs(np.linalg.norm(direction) - 1.0) > 1e-6:
                raise read.error(f"{key}.direction", "must be a unit vector")
            directions.append(direction)
            coefficients.append(positive(f"{key}.C"))
        reaction_name = read.string("propulsion.reaction_thruster")
        if reaction_name not in names:
            raise read.error("propulsion.reaction_thruster", f"no thruster named {reaction_name!r}")

        code_min = read.integer("propulsion.code_min")
        code_max = read.integer("propulsion.code_max")
        code_stop = read.integer("propulsion.code_stop")
        if not code_min < code_stop < code_max:
            raise read.error("propulsion.code_stop", "must lie strictly between code_min, code_max")
        deadband = read.integer("propulsion.deadband_codes")
        if not 0 <= deadband < min(code_stop - code_min, code_max - code_stop):
            raise read.error("propulsion.deadband_codes", "must be >= 0 and inside the code range")

        # The vehicle must float up when its motors stop: surfacing, its floating depth and the
        # pressure calibration all rest on B > W (docs/vehicle.md, "3. Hull, mass and buoyancy").
        rho, g, volume, m = (positive(k) for k in ("environment.rho", "environment.g",
                                                   "geometry.volume", "mass.m"))
        if m >= rho * volume:
            raise read.error("mass.m", (
                f"the vehicle must float, B > W (with its motors stopped it rises; "
                f"docs/vehicle.md, section 11): "
                f"W = m·g = {m * g:.2f} N, B = ρ·g·V = {rho * g * volume:.2f} N; ballast it "
                f"to a mass below {rho * volume:.3f} kg (ρ·V), or raise geometry.volume"))
        return cls(
            rho=positive("environment.rho"),
            g=positive("environment.g"),
            length=positive("geometry.length"),
            diameter=positive("geometry.diameter"),
            volume=positive("geometry.volume"),
            m=positive("mass.m"),
            inertia=[positive(f"mass.{k}") for k in ("Ix", "Iy", "Iz")],
            r_b=read.vector("mass.r_b", 3),
            added_mass=[read.non_positive(f"added_mass.{k}") for k in _ADDED_MASS_KEYS],
            linear_damping=[read.non_positive(f"damping.linear.{k}") for k in _LINEAR_KEYS],
            quadratic_damping=[
                read.non_positive(f"damping.quadratic.{k}") for k in _QUADRATIC_KEYS
            ],
            thruster_names=tuple(names),
            thruster_r=positions,
            thruster_dir=directions,
            thruster_C=coefficients,
            C_Mt=read.number("propulsion.C_Mt"),
            reaction_thruster=names.index(reaction_name),
            v_bus=positive("propulsion.v_bus"),
            code_min=code_min,
            code_max=code_max,
            code_stop=code_stop,
            deadband_codes=deadband,
            time_constant=positive("propulsion.time_constant"),
            source=source,
        )

    def perturbation_factors(self, fraction: float, seed: int | None) -> dict[str, float]:
        """The factors :meth:`perturbed` multiplies each coefficient by, keyed by name.

        Names are the vehicle file's: ``m`` (mass and volume together), ``Ix`` … ``Iz``, the
        added-mass (``X_udot`` …), linear (``X_u`` …) and quadratic (``X_uu`` …) damping
        derivatives, ``C_<thruster>`` for each thruster's thrust coefficient, and ``C_Mt``.
        Each is drawn uniformly from ``[1 - fraction, 1 + fraction]`` with
        ``numpy.random.default_rng(seed)``, in that order.

        Raises
        ------
        ValueError
            If ``fraction`` is not in [0, 1).
        """
        if not 0.0 <= fraction < 1.0:
            raise ValueError(f"perturbation fraction must be in [0, 1), got {fraction!r}")
        rng = np.random.default_rng(seed)
        names = (["m"], ["Ix", "Iy", "Iz"], _ADDED_MASS_KEYS, _LINEAR_KEYS, _QUADRATIC_KEYS,
                 [f"C_{n}" for n in self.thruster_names], ["C_Mt"])
        factors: dict[str, float] = {}
        for group in names:  # one draw per group, as the arrays are scaled
            draws = rng.uniform(1.0 - fraction, 1.0 + fraction, size=len(group))
            factors.update(zip(group, (float(x) for x in draws), strict=True))
        return factors

    def perturbed(self, fraction: float, seed: int | None) -> Vehicle:
        """A copy with every mass, hydrodynamic and thrust coefficient randomly scaled.

        Each coefficient is multiplied by its own factor from :meth:`perturbation_factors`,
        so the result is deterministic for a given seed. Perturbed: m and V (by one common
        factor, so the net buoyancy B - W keeps its sign), Ix, Iy, Iz, the added-mass, linear
        and quadratic damping derivatives, each thruster's C, and C_Mt. Unchanged: environment
        (rho, g), geometry (length, diameter, r_b, thruster positions and directions) and the
        motor driver settings.

        Parameters
        ----------
        fraction : float
            Relative half-width of the perturbation, 0 <= fraction < 1 (0.2 means +-20 %).
        seed : int or None
            Seed for the random generator (None: fresh entropy, not reproducible).

        Returns
        -------
        Vehicle
        """
        f = self.perturbation_factors(fraction, seed)

        def scale(values, keys) -> np.ndarray:
            return np.asarray(values) * np.array([f[k] for k in keys])

        return dataclasses.replace(
            self,
            m=self.m * f["m"],
            volume=self.volume * f["m"],
            inertia=scale(self.inertia, ["Ix", "Iy", "Iz"]),
            added_mass=scale(self.added_mass, _ADDED_MASS_KEYS),
            linear_damping=scale(self.linear_damping, _LINEAR_KEYS),
            quadratic_damping=scale(self.quadratic_damping, _QUADRATIC_KEYS),
            thruster_C=scale(self.thruster_C, [f"C_{n}" for n in self.thruster_names]),
            C_Mt=self.C_Mt * f["C_Mt"],
            source=f"{self.source} (perturbed +-{fraction:g}, seed {seed})",
        )


class _Reader:
    """Looks up dotted keys in a parsed document and checks them, naming key and file on error."""

    def __init__(self, document: dict[str, Any], source: str) -> None:
        self.document = document
        self.source = source

    def error(self, key: str, problem: str) -> VehicleFileError:
        return VehicleFileError(f"{self.source}: {key}: {problem}")

    def get(self, key: str) -> Any:
        node: Any = self.document
        # Keys look like "propulsion.thrusters[2].C"; split the list index off its table name.
        for part in key.replace("[", ".[").split("."):
            if part.startswith("["):
                node = node[int(part[1:-1])]
            elif isinstance(node, dict) and part in node:
                node = node[part]
            else:
                raise self.error(key, "missing (the packaged rovcore/vehicle.toml lists every key)")
        return node

    def number(self, key: str) -> float:
        value = self.get(key)
        # bool is an int subclass in Python, but `true` is never a meaningful coefficient.
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(key, f"must be a number, got {value!r}")
        if not math.isfinite(value):
            raise self.error(key, f"must be finite, got {value!r}")
        return float(value)

    def positive(self, key: str) -> float:
        value = self.number(key)
        if value <= 0.0:
            raise self.error(key, f"must be > 0, got {value!r}")
        return value

    def non_positive(self, key: str) -> float:
        value = self.number(key)
        if value > 0.0:
            raise self.error(key, f"must be <= 0 (Fossen's sign convention), got {value!r}")
        return value

    def integer(self, key: str) -> int:
        value = self.get(key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, f"must be an integer, got {value!r}")
        return value

    def string(self, key: str) -> str:
        value = self.get(key)
        if not isinstance(value, str) or not value:
            raise self.error(key, f"must be a non-empty string, got {value!r}")
        return value

    def vector(self, key: str, length: int) -> list[float]:
        value = self.get(key)
        if not isinstance(value, list) or len(value) != length:
            raise self.error(key, f"must be a list of {length} numbers, got {value!r}")
        return [self.number(f"{key}[{i}]") for i in range(length)]

    def table_list(self, key: str) -> list[dict[str, Any]]:
        value = self.get(key)
        if not isinstance(value, list) or not value or not all(isinstance(t, dict) for t in value):
            raise self.error(key, "must be a non-empty array of tables ([[...]])")
        return value
