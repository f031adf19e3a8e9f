"""Driving with an Xbox-style gamepad through SDL's GameController API (pygame's SDL 2).

SDL's GameController layer gives every supported pad the same names (an Xbox layout: sticks
``leftx``/``lefty``/``rightx``/``righty``, triggers ``lefttrigger``/``righttrigger``, buttons
``a b x y back guide start leftstick rightstick leftshoulder rightshoulder dpup dpdown dpleft
dpright``), so one map fits Xbox, PlayStation and most third-party pads.

The default map follows ArduSub's defaults with QGroundControl's "mode 3" sticks, changed only
where this vehicle differs (no position-hold mode, on/off lamps instead of dimmable lights, no
camera mount, and pitch is driven):

=================  =====================  =====================================================
control            action                 note (ArduSub default)
=================  =====================  =====================================================
left stick up/dn   heave (up / down)      throttle
left stick l/r     yaw                    yaw
right stick up/dn  surge (fwd / back)     forward
right stick l/r    sway                   lateral
RT − LT            pitch (nose up / down) — (ArduSub: camera tilt on the shoulders)
start              arm                    arm
back               disarm                 disarm
b                  MANUAL                 manual
x                  ALT_HOLD               depth hold
y                  STABILIZE              stabilize
guide (logo)       EMERGENCY: surface     shift
d-pad up / down    gain up / down         gain up / down
d-pad right / left lamps on / off         lights brighter / dimmer
a, sticks' clicks  (free)                 none, mount centre, input hold
shoulders          (free)                 mount tilt
=================  =====================  =====================================================

Dead zones: 10 % of full deflection on the sticks, 5 % on the triggers (re-scaled so the output
still reaches full scale).  Gain: starts at 50 %, 25 % to 100 % in steps of 25 %, and scales
every axis (ArduSub applies its gain onboard; this vehicle has none, so the station does).

**Remapping.**  ``$XDG_CONFIG_HOME/rov/gamepad.toml`` (usually ``~/.config/rov/gamepad.toml``;
``gamepad.json`` also works) or ``rov gcs --gamepad-map FILE`` is read over the default: each
key given replaces the default one and ``"none"`` removes a binding.  ``rov gcs
--print-gamepad-map`` prints :data:`DEFAULT_MAP_TOML` to start from.

**Safety.**  Input counts only once every stick and trigger has been seen at rest after the pad
was plugged in, so a pad plugged in with a stick held does not drive the vehicle.  Unplugging it
makes the station send neutral commands (and warn) instead of the last stick position: never a
stuck stick.  Plugging a pad back in is picked up by SDL's hot-plug events.

**Sending.**  :class:`ManualControlSender` paces MANUAL_CONTROL at 25 Hz while a pad is
connected, and sends a change at once (no sooner than 20 ms after the previous message), so the
latency from the stick to the vehicle is not the 40 ms of the period.
"""

from __future__ import annotations

import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

AXES = ("leftx", "lefty", "rightx", "righty", "lefttrigger", "righttrigger")
TRIGGERS = ("lefttrigger", "righttrigger")
BUTTONS = ("a", "b", "x", "y", "back", "guide", "start", "leftstick", "rightstick",
           "leftshoulder", "rightshoulder", "dpup", "dpdown", "dpleft", "dpright", "misc1",
           "paddle1", "paddle2", "paddle3", "paddle4", "touchpad")
PILOT_AXES = ("surge", "sway", "heave", "yaw", "pitch")
ACTIONS = ("arm", "disarm", "mode_manual", "mode_alt_hold", "mode_stabilize",
           "emergency", "lamps_on", "lamps_off", "lamps_toggle", "gain_up", "gain_down")
AXIS_FULL_SCALE = 32767  #: SDL's axis range is −32768…32767 (triggers 0…32767)

DEFAULT_MAP_TOML = """\
# Gamepad map for `rov gcs` (SDL GameController names; see `pydoc gcs.gamepad`).
# Copy to ~/.config/rov/gamepad.toml and change what you like: each key replaces the default,
# "none" removes a binding.
#
# Axes: leftx lefty rightx righty lefttrigger righttrigger.  SDL's y axes are positive DOWN,
# so "-lefty" means "left stick pushed forward".  Terms can be added: "righttrigger - lefttrigger".
[axes]
surge = "-righty"                      # right stick forward: forward
sway = "rightx"                        # right stick right: to starboard
heave = "-lefty"                       # left stick forward: up
yaw = "leftx"                          # left stick right: turn to starboard
pitch = "righttrigger - lefttrigger"   # right trigger: nose up, left trigger: nose down

# Fraction of full deflection ignored around rest (output re-scaled to still reach 1).
[deadzone]
sticks = 0.10
triggers = 0.05

# Buttons: a b x y back guide start leftstick rightstick leftshoulder rightshoulder
#          dpup dpdown dpleft dpright misc1 paddle1..paddle4 touchpad
# Actions: arm disarm mode_manual mode_alt_hold mode_stabilize emergency
#          lamps_on lamps_off lamps_toggle gain_up gain_down
[buttons]
start = "arm"
back = "disarm"
b = "mode_manual"
x = "mode_alt_hold"
y = "mode_stabilize"
guide = "emergency"
dpup = "gain_up"
dpdown = "gain_down"
dpright = "lamps_on"
dpleft = "lamps_off"

# Scales every axis; gain_up / gain_down step it.
[gain]
default = 0.5
min = 0.25
max = 1.0
step = 0.25
"""


class GamepadMapError(ValueError):
    """A gamepad map that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class AxisBinding:
    """A pilot axis as a sum of signed SDL axes, e.g. ``righttrigger - lefttrigger``."""

    terms: tuple[tuple[str, float], ...]  #: (SDL axis name, +1 or −1)

    @classmethod
    def parse(cls, text: str, where: str) -> AxisBinding | None:
        """Read ``"-lefty"`` or ``"righttrigger - lefttrigger"``; None for ``"none"``."""
        text = text.strip().lower()
        if text in ("", "none"):
            return None
        compact = text.replace(" ", "")
        terms = re.findall(r"([+-]?)([a-z]+)", compact)
        if not terms or "".join(s + n for s, n in terms) != compact:
            raise GamepadMapError(f"{where}: cannot read {text!r}; write e.g. \"-lefty\" or "
                                  "\"righttrigger - lefttrigger\"")
        out = []
        for sign, name in terms:
            if name not in AXES:
                raise GamepadMapError(f"{where}: unknown axis {name!r}; axes are "
                                      + ", ".join(AXES))
            out.append((name, -1.0 if sign == "-" else 1.0))
        return cls(tuple(out))

    def __str__(self) -> str:
        parts = [("-" if s < 0 else "+") + n for n, s in self.terms]
        return " ".join(parts).lstrip("+")


@dataclass
class GamepadMap:
    """Which axis drives what, which button does what, dead zones and gain steps."""

    axes: dict[str, AxisBinding]  #: pilot axis → binding
    buttons: dict[str, str]  #: SDL button name → action
    deadzone_sticks: float = 0.10  #: fraction of full deflection
    deadzone_triggers: float = 0.05
    gain_default: float = 0.5
    gain_min: float = 0.25
    gain_max: float = 1.0
    gain_step: float = 0.25
    source: str = field(default="default", compare=False)  #: where it was read from

    @classmethod
    def from_dict(cls, doc: dict, where: str, base: GamepadMap | None = None) -> GamepadMap:
        """Build a map from a parsed TOML/JSON document, over ``base`` (or nothing)."""
        axes = dict(base.axes) if base else {}
        buttons = dict(base.buttons) if base else {}
        unknown = set(doc) - {"axes", "deadzone", "buttons", "gain"}
        if unknown:
            raise GamepadMapError(f"{where}: unknown table(s) {', '.join(sorted(unknown))}; "
                                  "use axes, deadzone, buttons, gain")
        for name, text in _table(doc, "axes", where).items():
            if name not in PILOT_AXES:
                raise GamepadMapError(f"{where}: [axes] {name}: pilot axes are "
                                      + ", ".join(PILOT_AXES))
            binding = AxisBinding.parse(str(text), f"{where}: [axes] {name}")
            if binding is None:
                axes.pop(name, None)
            else:
                axes[name] = binding
        for button, action in _table(doc, "buttons", where).items():
            if button not in BUTTONS:
                raise GamepadMapError(f"{where}: [buttons] unknown button {button!r}; buttons "
                                      "are " + ", ".join(BUTTONS))
            action = str(action).strip().lower()
            if action == "none":
                buttons.pop(button, None)
            elif action not in ACTIONS:
                raise GamepadMapError(f"{where}: [buttons] {button} = {action!r}: actions are "
                                      + ", ".join(ACTIONS))
            else:
                buttons[button] = action
        m = cls(axes, buttons, **({} if base is None else {
            k: getattr(base, k) for k in ("deadzone_sticks", "deadzone_triggers", "gain_default",
                                          "gain_min", "gain_max", "gain_step")}))
        dz = _table(doc, "deadzone", where)
        m.deadzone_sticks = _number(dz, "sticks", m.deadzone_sticks, 0.0, 0.9, where)
        m.deadzone_triggers = _number(dz, "triggers", m.deadzone_triggers, 0.0, 0.9, where)
        g = _table(doc, "gain", where)
        m.gain_min = _number(g, "min", m.gain_min, 0.01, 1.0, where)
        m.gain_max = _number(g, "max", m.gain_max, m.gain_min, 1.0, where)
        m.gain_default = _number(g, "default", m.gain_default, m.gain_min, m.gain_max, where)
        m.gain_step = _number(g, "step", m.gain_step, 0.01, 1.0, where)
        m.source = where
        return m

    @classmethod
    def load(cls, path: str | Path) -> GamepadMap:
        """Read a ``.toml`` or ``.json`` map file over the default map.

        Raises
        ------
        GamepadMapError
            When the file cannot be read or has a mistake; the message says where.
        """
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise GamepadMapError(f"{path}: cannot read it ({e.strerror})") from None
        try:
            doc = json.loads(text) if path.suffix == ".json" else tomllib.loads(text)
        except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
            raise GamepadMapError(f"{path}: {e}") from None
        if not isinstance(doc, dict):
            raise GamepadMapError(f"{path}: expected tables axes, deadzone, buttons, gain")
        return cls.from_dict(doc, str(path), base=DEFAULT_MAP)

    def action_buttons(self) -> dict[str, str]:
        """Action → the button bound to it (the first one), for help texts."""
        out: dict[str, str] = {}
        for button, action in self.buttons.items():
            out.setdefault(action, button)
        return out


def _table(doc: dict, name: str, where: str) -> dict:
    t = doc.get(name, {})
    if not isinstance(t, dict):
        raise GamepadMapError(f"{where}: [{name}] must be a table")
    return t


def _number(t: dict, key: str, default: float, lo: float, hi: float, where: str) -> float:
    if key not in t:
        return default
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not lo <= v <= hi:
        raise GamepadMapError(f"{where}: {key} = {v!r} must be a number in [{lo:g}, {hi:g}]")
    return float(v)


DEFAULT_MAP = GamepadMap.from_dict(tomllib.loads(DEFAULT_MAP_TOML), "default")


def config_path() -> Path:
    """Where the user's map lives: ``$XDG_CONFIG_HOME/rov/gamepad.toml`` (or ``.json``)."""
    root = Path(os.environ.get("XDG_CONFIG_HOME") or Path.home() / ".config") / "rov"
    toml_path = root / "gamepad.toml"
    json_path = root / "gamepad.json"
    return json_path if json_path.exists() and not toml_path.exists() else toml_path


def load_map(path: str | Path | None = None) -> tuple[GamepadMap, str | None]:
    """The map to use and a problem to show (None if fine).

    ``path`` given: that file (its problems are reported, the default is used meanwhile).
    Otherwise the user's config file if it exists, else the default map.
    """
    if path is None:
        path = config_path()
        if not path.exists():
            return DEFAULT_MAP, None
    try:
        return GamepadMap.load(path), None
    except GamepadMapError as e:
        return DEFAULT_MAP, f"gamepad map not used: {e}"


def apply_deadzone(value: float, deadzone: float) -> float:
    """``value`` (−1…1) with ``|value| < deadzone`` set to 0 and the rest re-scaled to −1…1."""
    a = abs(value)
    if a <= deadzone:
        return 0.0
    return math.copysign(min(1.0, (a - deadzone) / (1.0 - deadzone)), value)


@dataclass(frozen=True)
class PilotCommand:
    """The operator's demand, each axis in −1…1 before the gain.

    surge + forward, sway + starboard, heave + **up** (MANUAL_CONTROL's convention), yaw + to
    starboard, pitch + nose up.
    """

    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0
    yaw: float = 0.0
    pitch: float = 0.0

    def manual_control(self, gain: float = 1.0) -> tuple[int, int, int, int, int]:
        """``(x, y, z, r, s)`` of MANUAL_CONTROL in ArduSub's scaling (z 500 = neutral)."""
        def scale(v: float) -> int:
            return int(round(1000 * max(-1.0, min(1.0, gain * v))))

        z = 500 + int(round(500 * max(-1.0, min(1.0, gain * self.heave))))
        return scale(self.surge), scale(self.sway), z, scale(self.yaw), scale(self.pitch)


NEUTRAL = PilotCommand()
NEUTRAL_FIELDS = NEUTRAL.manual_control()


@dataclass
class PadReading:
    """What one poll of the pad gave."""

    command: PilotCommand | None = None  #: None when no pad is connected
    buttons: int = 0  #: bit i set while SDL button i is held (sent in MANUAL_CONTROL)
    actions: list[str] = field(default_factory=list)  #: buttons pressed since the last poll
    events: list[str] = field(default_factory=list)  #: "connected" / "disconnected" lines


def read_axes(raw: dict[str, int], mapping: GamepadMap) -> PilotCommand:
    """A pilot command from raw SDL axis values (−32768…32767) through the map's dead zones."""
    values = {}
    for axis in PILOT_AXES:
        binding = mapping.axes.get(axis)
        total = 0.0
        if binding is not None:
            for name, sign in binding.terms:
                dz = mapping.deadzone_triggers if name in TRIGGERS else mapping.deadzone_sticks
                total += sign * apply_deadzone(raw.get(name, 0) / AXIS_FULL_SCALE, dz)
        values[axis] = max(-1.0, min(1.0, total))
    return PilotCommand(**values)


def at_rest(raw: dict[str, int], mapping: GamepadMap) -> bool:
    """Whether every bound axis reads within its dead zone."""
    return read_axes(raw, mapping) == NEUTRAL


class Gamepad:
    """The first SDL game controller, opened when plugged in and closed when unplugged.

    Parameters
    ----------
    mapping : GamepadMap

    Notes
    -----
    Call :meth:`start` once, then :meth:`poll` from a timer (every 10 ms).  SDL runs with its
    dummy video driver: the station's window is Qt's, SDL is only asked for the pad.
    """

    def __init__(self, mapping: GamepadMap = DEFAULT_MAP) -> None:
        self.map = mapping
        self.gain = mapping.gain_default
        self.error: str | None = None  #: why there is no gamepad support, if there is none
        self.name = ""  #: the connected pad's name, "" when none
        self.at_rest_seen = False  #: sticks seen at rest since the pad was plugged in
        self._controller = None
        self._instance_id: int | None = None
        self._held: set[str] = set()
        self._pg = None

    @property
    def connected(self) -> bool:
        """Whether a pad is open now."""
        return self._controller is not None

    def start(self) -> bool:
        """Start SDL's game-controller support; return False (and set :attr:`error`) if not."""
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # SDL never opens a window here
        # The station's window has the focus, not SDL's (it has none): still hear the pad.
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        try:
            import pygame
            from pygame._sdl2 import controller

            pygame.display.init()  # SDL's event queue (hot-plug events) needs the video part
            controller.init()
        except Exception as e:  # no SDL, no pygame, a broken driver: drive without a pad
            self.error = f"no gamepad support: {type(e).__name__}: {e}"
            return False
        self._pg, self._sdl = pygame, controller
        for index in range(controller.get_count()):
            if self._open(index):
                break
        return True

    def _open(self, device_index: int) -> bool:
        c = self._sdl
        if self._controller is not None or not c.is_controller(device_index):
            return False
        try:
            pad = c.Controller(device_index)
        except Exception:  # unplugged again between the event and the open
            return False
        self._controller = pad
        self._instance_id = pad.as_joystick().get_instance_id()
        self.name = pad.name or "gamepad"
        self.at_rest_seen = False
        self._held = set()
        return True

    def _close(self) -> None:
        pad, self._controller, self._instance_id = self._controller, None, None
        self.name = ""
        if pad is not None:
            try:
                pad.quit()
            except Exception:
                pass

    def poll(self) -> PadReading:
        """Handle hot-plug events and read the pad (see :class:`PadReading`)."""
        out = PadReading()
        if self._pg is None:
            return out
        pg = self._pg
        for ev in pg.event.get():
            if ev.type == pg.CONTROLLERDEVICEADDED and self._open(ev.device_index):
                out.events.append(f"gamepad connected: {self.name}")
            elif ev.type == pg.CONTROLLERDEVICEREMOVED and ev.instance_id == self._instance_id:
                out.events.append(f"gamepad unplugged: {self.name}")
                self._close()
        pad = self._controller
        if pad is not None and not pad.attached():  # a removal whose event we missed
            out.events.append(f"gamepad unplugged: {self.name}")
            self._close()
            pad = None
        if pad is None:
            return out
        raw = {name: pad.get_axis(i) for i, name in enumerate(AXES)}
        held = set()
        for i, name in enumerate(BUTTONS[:15]):  # the 15 buttons every SDL controller has
            if pad.get_button(i):
                held.add(name)
                out.buttons |= 1 << i
        for name in sorted(held - self._held):
            action = self.map.buttons.get(name)
            if action is not None:
                out.actions.append(action)
                self._gain_action(action)
        self._held = held
        if not self.at_rest_seen:
            self.at_rest_seen = at_rest(raw, self.map)
        out.command = read_axes(raw, self.map) if self.at_rest_seen else NEUTRAL
        return out

    def _gain_action(self, action: str) -> None:
        m = self.map
        if action == "gain_up":
            self.gain = min(m.gain_max, round(self.gain + m.gain_step, 6))
        elif action == "gain_down":
            self.gain = max(m.gain_min, round(self.gain - m.gain_step, 6))

    def close(self) -> None:
        """Release the pad."""
        self._close()


class ManualControlSender:
    """When to send MANUAL_CONTROL: every 1/25 s, and at once when the command changes.

    The steady sends keep their phase (the next one is due one period after the previous
    *due time*, not after the poll that happened to send it), so polling every 10 ms still
    gives 25 Hz on average rather than rounding each period up to the next poll.

    Parameters
    ----------
    rate_hz : float
        The steady rate while active.
    min_gap_s : float
        A change is sent at once, but never sooner than this after the previous message.
    """

    def __init__(self, rate_hz: float = 25.0, min_gap_s: float = 0.02) -> None:
        self.period_s = 1.0 / rate_hz
        self.min_gap_s = min_gap_s
        self.last_s = -math.inf
        self.next_s = -math.inf
        self.last_fields: tuple | None = None

    def due(self, now_s: float, fields: tuple) -> bool:
        """Whether ``fields`` should go out at ``now_s`` (s); if so it counts as sent."""
        steady = now_s >= self.next_s - 1e-9
        changed = fields != self.last_fields and now_s - self.last_s >= self.min_gap_s - 1e-9
        if not (steady or changed):
            return False
        if changed and not steady:
            self.next_s = now_s + self.period_s  # a new phase from the change
        else:
            self.next_s += self.period_s
            if self.next_s <= now_s:  # after a pause (or the first send): start afresh
                self.next_s = now_s + self.period_s
        self.last_s, self.last_fields = now_s, fields
        return True
