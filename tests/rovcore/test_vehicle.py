"""The vehicle file: its numbers agree with their stated derivations; loading and perturbing."""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from rovcore.vehicle import DEFAULT_VEHICLE_FILE, Vehicle, VehicleFileError

# The derivations written beside the numbers in rovcore/vehicle.toml, recomputed here from the
# hull's length and diameter, so that a wrong number in the data file fails a test.
RHO, G = 998.0, 9.81
L_HULL, D_HULL = 1.85, 0.22
A, B = L_HULL / 2, D_HULL / 2
REL = 0.01  # the data file's numbers must agree with their derivations within 1 %


def lamb_k_factors(a: float, b: float) -> tuple[float, float, float]:
    """Lamb's added-mass coefficients (k1 axial, k2 transverse, k' rotation), prolate spheroid."""
    e = math.sqrt(1 - (b / a) ** 2)
    log_term = math.log((1 + e) / (1 - e))
    alpha0 = 2 * (1 - e**2) / e**3 * (0.5 * log_term - e)
    beta0 = 1 / e**2 - (1 - e**2) / (2 * e**3) * log_term
    k1 = alpha0 / (2 - alpha0)
    k2 = beta0 / (2 - beta0)
    k_rot = e**4 * (beta0 - alpha0) / ((2 - e**2) * (2 * e**2 - (2 - e**2) * (beta0 - alpha0)))
    return k1, k2, k_rot


def expected() -> dict[str, float]:
    volume = 4 / 3 * math.pi * A * B**2
    m = RHO * volume - 0.2
    Ix = 2 / 5 * m * B**2
    k1, k2, k_rot = lamb_k_factors(A, B)
    I_fluid = RHO * volume * (A**2 + B**2) / 5
    X_uu = -0.5 * RHO * 0.3 * math.pi * B**2
    Y_vv = -0.5 * RHO * 1.1 * math.pi * A * B
    M_qq = -0.5 * RHO * 1.1 * 4 / 15 * D_HULL * A**4
    describing = 8 / (3 * math.pi) * 0.1
    buoyancy = RHO * G * volume
    C = 50 / 24**2
    return {
        "volume": volume,
        "m": m,
        "Ix": Ix,
        "Iy": m * (A**2 + B**2) / 5,
        "X_udot": -k1 * RHO * volume,
        "Y_vdot": -k2 * RHO * volume,
        "M_qdot": -k_rot * I_fluid,
        "X_uu": X_uu,
        "Y_vv": Y_vv,
        "M_qq": M_qq,
        "X_u": describing * X_uu,
        "Y_v": describing * Y_vv,
        "M_q": describing * M_qq,
        "K_p": -2 * 0.2 * math.sqrt(buoyancy * 0.02 * Ix),
        "C": C,
        "C_Mt": 0.1 * 0.076 * C,
    }


@pytest.fixture(scope="module")
def veh() -> Vehicle:
    return Vehicle.load()


@pytest.fixture(scope="module")
def document() -> dict:
    with open(DEFAULT_VEHICLE_FILE, "rb") as stream:
        return tomllib.load(stream)


@pytest.mark.parametrize(
    ("ratio", "k1", "k2", "k_rot"),
    # Lamb (1932) §373 table of inertia coefficients for prolate spheroids, a/b = 2 ... 10.
    [(2, 0.210, 0.704, 0.240), (4, 0.082, 0.860, 0.608), (5, 0.059, 0.895, 0.701),
     (8, 0.029, 0.945, 0.840), (10, 0.021, 0.960, 0.883)],
)  # fmt: skip
def test_k_factor_formulas_reproduce_lambs_table(ratio, k1, k2, k_rot):
    np.testing.assert_allclose(lamb_k_factors(ratio, 1.0), (k1, k2, k_rot), atol=1.5e-3)


def test_geometry_and_mass(veh):
    exp = expected()
    assert veh.length == L_HULL and veh.diameter == D_HULL
    assert veh.rho == RHO and veh.g == G
    assert veh.volume == pytest.approx(exp["volume"], rel=REL)
    assert veh.m == pytest.approx(exp["m"], rel=REL)
    # Slightly positive: B - W = 0.2 kg * g, so the vehicle rises when the motors stop.
    assert veh.B - veh.W == pytest.approx(0.2 * G, rel=REL)
    np.testing.assert_allclose(veh.inertia, [exp["Ix"], exp["Iy"], exp["Iy"]], rtol=REL)
    np.testing.assert_allclose(veh.r_b, [0.0, 0.0, -0.02])


def test_added_mass_agrees_with_lamb(veh):
    exp = expected()
    X_udot, Y_vdot, Z_wdot, K_pdot, M_qdot, N_rdot = veh.added_mass
    assert X_udot == pytest.approx(exp["X_udot"], rel=REL)
    assert Y_vdot == pytest.approx(exp["Y_vdot"], rel=REL)
    assert Z_wdot == pytest.approx(exp["Y_vdot"], rel=REL)
    assert K_pdot == 0.0
    assert M_qdot == pytest.approx(exp["M_qdot"], rel=REL)
    assert N_rdot == pytest.approx(exp["M_qdot"], rel=REL)


def test_damping_agrees_with_derivations(veh):
    exp = expected()
    np.testing.assert_allclose(
        veh.quadratic_damping,
        [exp["X_uu"], exp["Y_vv"], exp["Y_vv"], 0.0, exp["M_qq"], exp["M_qq"]],
        rtol=REL,
    )
    np.testing.assert_allclose(
        veh.linear_damping,
        [exp["X_u"], exp["Y_v"], exp["Y_v"], exp["K_p"], exp["M_q"], exp["M_q"]],
        rtol=REL,
    )


def test_fossen_signs(veh):
    assert np.all(veh.added_mass <= 0)
    assert np.all(veh.linear_damping < 0)
    assert np.all(veh.quadratic_damping <= 0)


def test_thrusters(veh):
    exp = expected()
    assert veh.thruster_names == ("T", "yf", "yr", "zf", "zr")
    np.testing.assert_allclose(
        veh.thruster_r,
        [[-0.92, 0, 0], [0.60, 0, 0], [-0.63, 0, 0], [0.55, 0, 0], [-0.58, 0, 0]],
    )
    np.testing.assert_allclose(
        veh.thruster_dir, [[1, 0, 0], [0, 1, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1]]
    )
    np.testing.assert_allclose(veh.thruster_C, exp["C"], rtol=REL)
    assert veh.C_Mt == pytest.approx(exp["C_Mt"], rel=REL)
    assert veh.thruster_names[veh.reaction_thruster] == "T"
    assert veh.thruster_index("zr") == 4
    with pytest.raises(ValueError, match="unknown thruster"):
        veh.thruster_index("nope")
    assert (veh.v_bus, veh.code_min, veh.code_stop, veh.code_max) == (24.0, 0, 127, 255)
    assert veh.deadband_codes == 3
    assert veh.time_constant == 0.1


def test_every_number_in_the_file_has_a_comment():
    for number, line in enumerate(DEFAULT_VEHICLE_FILE.read_text().splitlines(), start=1):
        stripped = line.strip()
        if "=" in stripped and not stripped.startswith("#") and "name" not in stripped:
            assert "#" in stripped, f"vehicle.toml line {number} has no source or derivation"


def test_arrays_are_read_only(veh):
    with pytest.raises(ValueError):
        veh.added_mass[0] = 1.0
    with pytest.raises(AttributeError):
        veh.m = 1.0


# --- perturbed ----------------------------------------------------------------------------------

PERTURBED = ("inertia", "added_mass", "linear_damping", "quadratic_damping", "thruster_C")
UNCHANGED = ("rho", "g", "length", "diameter", "r_b", "thruster_r", "thruster_dir", "v_bus")


def test_perturbed_stays_within_the_bound(veh):
    fraction = 0.2
    for seed in range(20):
        other = veh.perturbed(fraction, seed)
        for name in PERTURBED:
            nominal, value = getattr(veh, name), getattr(other, name)
            lo = np.minimum(nominal * (1 - fraction), nominal * (1 + fraction))
            hi = np.maximum(nominal * (1 - fraction), nominal * (1 + fraction))
            assert np.all((lo <= value) & (value <= hi)), name
        for name in ("m", "volume", "C_Mt"):
            ratio = getattr(other, name) / getattr(veh, name)
            assert 1 - fraction <= ratio <= 1 + fraction, name
        for name in UNCHANGED:
            np.testing.assert_array_equal(getattr(other, name), getattr(veh, name))


def test_perturbed_changes_each_coefficient_independently(veh):
    other = veh.perturbed(0.2, seed=1)
    ratios = np.concatenate(
        [getattr(other, name)[getattr(veh, name) != 0] / getattr(veh, name)[getattr(veh, name) != 0]
         for name in PERTURBED]
    )  # fmt: skip
    assert np.all(ratios != 1.0)
    assert len(np.unique(np.round(ratios, 12))) == len(ratios)


def test_perturbed_keeps_the_sign_of_net_buoyancy(veh):
    for seed in range(50):
        other = veh.perturbed(0.5, seed)
        assert other.B - other.W > 0
        assert other.m / other.volume == pytest.approx(veh.m / veh.volume, rel=1e-12)


def test_perturbed_is_deterministic_for_a_seed(veh):
    a, b, c = veh.perturbed(0.1, 7), veh.perturbed(0.1, 7), veh.perturbed(0.1, 8)
    for name in (*PERTURBED, "m", "volume", "C_Mt"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.added_mass, c.added_mass)


def test_perturbed_with_zero_fraction_is_the_nominal_vehicle(veh):
    other = veh.perturbed(0.0, 3)
    for name in (*PERTURBED, "m", "volume", "C_Mt"):
        np.testing.assert_array_equal(getattr(other, name), getattr(veh, name))


def test_perturbation_factors_name_what_perturbed_scales(veh):
    factors = veh.perturbation_factors(0.25, 11)
    other = veh.perturbed(0.25, 11)
    assert other.m / veh.m == pytest.approx(factors["m"], rel=1e-12)
    assert other.inertia[1] / veh.inertia[1] == pytest.approx(factors["Iy"], rel=1e-12)
    assert other.added_mass[2] / veh.added_mass[2] == pytest.approx(factors["Z_wdot"], rel=1e-12)
    assert other.linear_damping[5] / veh.linear_damping[5] == pytest.approx(factors["N_r"],
                                                                            rel=1e-12)
    assert other.quadratic_damping[4] / veh.quadratic_damping[4] == pytest.approx(
        factors["M_qq"], rel=1e-12)
    name = veh.thruster_names[3]
    assert other.thruster_C[3] / veh.thruster_C[3] == pytest.approx(factors[f"C_{name}"],
                                                                    rel=1e-12)
    assert other.C_Mt / veh.C_Mt == pytest.approx(factors["C_Mt"], rel=1e-12)
    assert len(factors) == 1 + 3 + 18 + veh.n_thrusters + 1


@pytest.mark.parametrize("fraction", [-0.1, 1.0, 2.0])
def test_perturbed_refuses_a_bad_fraction(veh, fraction):
    with pytest.raises(ValueError, match="fraction"):
        veh.perturbed(fraction, 0)


# --- broken files -------------------------------------------------------------------------------


def without_line(path: Path, key: str, occurrence: int = 0) -> str:
    """The packaged file's text with the `occurrence`-th line assigning `key` removed."""
    lines = DEFAULT_VEHICLE_FILE.read_text().splitlines(keepends=True)
    hits = [i for i, line in enumerate(lines) if line.split("=")[0].strip() == key]
    del lines[hits[occurrence]]
    path.write_text("".join(lines))
    return str(path)


@pytest.mark.parametrize(
    ("key", "occurrence", "named"),
    [
        ("m", 0, "mass.m"),
        ("Y_vdot", 0, "added_mass.Y_vdot"),
        ("M_qq", 0, "damping.quadratic.M_qq"),
        ("C", 2, "propulsion.thrusters[2].C"),
        ("rho", 0, "environment.rho"),
    ],
)
def test_missing_key_names_key_and_file(tmp_path, key, occurrence, named):
    path = without_line(tmp_path / "broken.toml", key, occurrence)
    with pytest.raises(VehicleFileError) as info:
        Vehicle.load(path)
    message = str(info.value)
    assert named in message and path in message and "missing" in message
    assert "\n" not in message


def _edit(document: dict, key: str, value: object) -> dict:
    edited = copy.deepcopy(document)
    *tables, last = key.split(".")
    node = edited
    for table in tables:
        node = node[table]
    node[last] = value
    return edited


@pytest.mark.parametrize(
    ("key", "value", "problem"),
    [
        ("mass.m", "46", "must be a number"),
        ("mass.m", -1.0, "must be > 0"),
        ("mass.Ix", float("nan"), "finite"),
        ("mass.r_b", [0.0, -0.02], "list of 3"),
        ("added_mass.X_udot", 1.27, "<= 0"),
        ("damping.linear.X_u", 0.5, "<= 0"),
        ("geometry.volume", True, "must be a number"),
        ("propulsion.reaction_thruster", "main", "no thruster"),
        ("propulsion.code_stop", 300, "between"),
    ],
)
def test_invalid_entry_names_key_and_file(document, key, value, problem):
    with pytest.raises(VehicleFileError) as info:
        Vehicle.from_dict(_edit(document, key, value), source="test.toml")
    message = str(info.value)
    assert message.startswith(f"test.toml: {key}") and problem in message
    assert "\n" not in message


@pytest.mark.parametrize("light_kg", [0.0, -0.5], ids=["neutral", "heavy"])
def test_a_vehicle_that_does_not_float_is_refused_saying_what_to_do(document, light_kg):
    """The specification's vehicle floats up when its motors stop (B > W): surfacing, its
    floating depth and the pressure calibration rest on it.  A vehicle file that is neutral or
    heavy is refused when it is read, in one line a user can act on (`rov` prints a UserError
    without a traceback), not later by a ValueError deep in the autopilot."""
    from rovcore import UserError

    rho_v = document["environment"]["rho"] * document["geometry"]["volume"]
    with pytest.raises(VehicleFileError) as info:
        Vehicle.from_dict(_edit(document, "mass.m", rho_v - light_kg), source="test.toml")
    message = str(info.value)
    assert isinstance(info.value, UserError)
    assert message.startswith("test.toml: mass.m: the vehicle must float") and "\n" not in message
    assert "B > W" in message and "geometry.volume" in message, message
    assert f"below {rho_v:.3f} kg" in message, message  # the number to aim for


def test_every_perturbed_plant_still_floats(veh):
    """Perturbed plants (--perturb, a campaign's perturb) scale m and V together: each one has
    a floating depth, the nominal one."""
    from rovcore.model import floating_depth

    for fraction, seed in [(0.25, s) for s in range(50)] + [(0.9, 1)]:
        other = veh.perturbed(fraction, seed)
        assert floating_depth(other) == pytest.approx(floating_depth(veh), abs=1e-9)


def test_invalid_thruster_direction_is_refused(document):
    broken = copy.deepcopy(document)
    broken["propulsion"]["thrusters"][1]["direction"] = [0.0, 2.0, 0.0]
    with pytest.raises(VehicleFileError, match=r"propulsion\.thrusters\[1\]\.direction.*unit"):
        Vehicle.from_dict(broken, source="x.toml")


def test_duplicate_thruster_name_is_refused(document):
    broken = copy.deepcopy(document)
    broken["propulsion"]["thrusters"][1]["name"] = "T"
    with pytest.raises(VehicleFileError, match="duplicate"):
        Vehicle.from_dict(broken, source="x.toml")


def test_not_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[mass\nm = 1\n")
    with pytest.raises(VehicleFileError, match="not valid TOML"):
        Vehicle.load(bad)
    with pytest.raises(VehicleFileError, match="cannot read"):
        Vehicle.load(tmp_path / "absent.toml")


def test_load_default_and_explicit_path_agree(veh):
    explicit = Vehicle.load(DEFAULT_VEHICLE_FILE)
    np.testing.assert_array_equal(explicit.added_mass, veh.added_mass)
    assert explicit.source == str(DEFAULT_VEHICLE_FILE)
