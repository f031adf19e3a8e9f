"""The controllers' configs: each reads its parameter group of rovcore/parameters.toml, every
parameter of it, and a missing name fails when the config is built, naming it."""

from dataclasses import fields

import pytest

from control.config import DecConfig, LqConfig, RefLimits, SurfaceConfig
from rovcore.params import ParamError, load_definitions

DEFINITIONS = load_definitions()  # rovcore/parameters.toml itself, not a registry
DEFAULTS = {d.name: d.default for d in DEFINITIONS}

#: each config, and what it reads: its group, and the parameters of other groups it needs
CONFIGS = {DecConfig: ("dec", {"REF_RATE_MAX"}), LqConfig: ("lq", set()),
           SurfaceConfig: ("surface", set()), RefLimits: ("ref", set())}
#: read by no config: which controller flies is the modes' choice (autopilot.modes)
NO_CONFIG = {"CTL_TYPE"}


class Recording(dict):
    """The default values, noting each name read."""

    def __init__(self, values):
        super().__init__(values)
        self.read: set[str] = set()

    def __getitem__(self, name):
        self.read.add(name)
        return super().__getitem__(name)


def group(config) -> set[str]:
    name, others = CONFIGS[config]
    return {d.name for d in DEFINITIONS if d.group == name and d.name not in NO_CONFIG} | others


def changed_value(name: str) -> float:
    """A value of ``name`` within its range, other than its default."""
    d = next(d for d in DEFINITIONS if d.name == name)
    if d.integer:
        return d.min if d.default != d.min else d.max
    return 0.5 * (d.default + (d.max if d.default < d.max else d.min))


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.__name__)
def test_a_config_reads_every_parameter_of_its_group_and_only_those(config):
    values = Recording(DEFAULTS)
    config.from_params(values)
    assert values.read == group(config), (
        f"{config.__name__} read {sorted(values.read - group(config))} beyond its group and "
        f"left {sorted(group(config) - values.read)} of it unread")


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.__name__)
def test_every_field_follows_a_parameter_and_every_parameter_moves_a_field(config):
    defaults = config.from_params(DEFAULTS)
    moved = set()
    for name in sorted(group(config)):
        changed = config.from_params({**DEFAULTS, name: changed_value(name)})
        differ = {f.name for f in fields(config)
                  if getattr(changed, f.name) != getattr(defaults, f.name)}
        assert differ, f"{config.__name__}: {name} changes no field"
        moved |= differ
    assert moved == {f.name for f in fields(config)}, (
        f"{config.__name__}: no parameter sets {sorted({f.name for f in fields(config)} - moved)}")


@pytest.mark.parametrize("config", CONFIGS, ids=lambda c: c.__name__)
def test_a_missing_parameter_fails_when_the_config_is_built_naming_it(config):
    for name in sorted(group(config)):
        values = {n: v for n, v in DEFAULTS.items() if n != name}
        with pytest.raises(ParamError, match=f"{config.__name__}: no parameter '{name}'"):
            config.from_params(values)


def test_a_config_is_a_snapshot_of_the_values_in_si():
    dec = DecConfig.from_params({**DEFAULTS, "REF_RATE_MAX": 90.0, "DEC_DEPTH_USE_DZ": 0.0})
    assert dec.rate_max_rad_s == pytest.approx(1.5707963267948966) and not dec.depth_use_rate
    lq = LqConfig.from_params({**DEFAULTS, "LQ_LAM2_TH": 0.5, "LQ_KI_RULE": 0.0})
    assert lq.lam2 == (DEFAULTS["LQ_LAM2_D"], 0.5, DEFAULTS["LQ_LAM2_PSI"]) and lq.ki_rule == 0
    with pytest.raises(AttributeError):
        lq.full = True  # frozen: a change is a new config
