"""The commands the vehicle supports, in one registry (:data:`COMMANDS`): for each, the
parameters it uses (as the MAVLink command definitions give them), the ground-station link's
method that executes it (``flightstack.gcs.link.GroundStationLink``) and what it does. A new
command: its entry here and its method there.

Ground stations send NaN in every parameter a command does not use (MAVSDK always, in
COMMAND_LONG), and the definitions (``common.xml``) give NaN a meaning in some parameters that
are used ("the current heading", "the default"). Each command the vehicle supports is declared
in :data:`COMMANDS` with the parameters it uses (1..7), each a :class:`Param`:

- a plain one must be a finite number: NaN or infinity is refused, naming the parameter;
- one with a ``nan`` meaning takes NaN as that meaning (the value :attr:`Param.default` is what
  the command then sees); infinity is refused;
- an ``unset_only`` one is a latitude or longitude: this vehicle has no global position and
  flies where it is, so only "not set" is taken (NaN or 0; in COMMAND_INT 0 or INT32_MAX).

Every parameter not declared is unused: any value is accepted and ignored.

COMMAND_INT carries the same commands (:func:`command_int_params`): params 1-4 as they are, x
and y as params 5 and 6 (degE7 in the global frames of the position commands, whole numbers
otherwise), z as param 7; the position commands (NAV_TAKEOFF, NAV_LAND) take the global frames
only, where z is the altitude of the local frame's floor plane (home on the floor: the height).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from flightstack.mavlink.protocol import mavlink

__all__ = ["Param", "Command", "COMMANDS", "command_name", "command_int_params", "read_params", "commands_text"]

INT32_MAX = 2 ** 31 - 1


@dataclass(frozen=True)
class Param:
    """One used command parameter: its name; what NaN means in it (None: NaN refused) and the
    value the command then sees; ``unset_only``: a position the vehicle cannot fly to."""

    name: str
    nan: str | None = None
    default: float = math.nan
    unset_only: bool = False


_LAT, _LON = Param("latitude", unset_only=True), Param("longitude", unset_only=True)

@dataclass(frozen=True)
class Command:
    """A supported command: ``params`` {parameter number: :class:`Param`} the parameters it
    uses; ``execute`` the name of the ``GroundStationLink`` method that executes it
    (``(params, t_s) -> (MAV_RESULT, refusal or '', messages after the ACK)``); ``does`` what
    it does, one line."""

    params: dict
    execute: str
    does: str


#: command -> Command: every command the vehicle supports
COMMANDS = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: Command(
        {1: Param("arm"), 2: Param("force", nan="no force", default=0.0)}, "_arm",
        "arm (with the pre-arm checks of flightstack.modes) or disarm"),
    mavlink.MAV_CMD_DO_SET_MODE: Command(
        {1: Param("base mode"), 2: Param("custom mode")}, "_set_mode", "change the flight mode (custom modes)"),
    mavlink.MAV_CMD_NAV_TAKEOFF: Command(
        {4: Param("yaw deg", nan="the heading held"), 5: _LAT, 6: _LON,
         7: Param("height m", nan="position_control.takeoff_height_m")}, "_takeoff", "take off to param7 m"),
    mavlink.MAV_CMD_NAV_LAND: Command(
        {4: Param("yaw deg", nan="the heading of now"), 5: _LAT, 6: _LON}, "_land", "land where the vehicle is"),
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: Command(
        {1: Param("message id"), 2: Param("interval us")}, "_message_interval",
        "set a stream's interval (the HEARTBEAT never slower than 1 Hz)"),
    mavlink.MAV_CMD_REQUEST_MESSAGE: Command(
        {1: Param("message id")}, "_request_message", "send AUTOPILOT_VERSION or any message streamed once"),
    mavlink.MAV_CMD_PREFLIGHT_STORAGE: Command(
        {1: Param("parameter storage")}, "_storage", "write the parameters to files (by a writer thread)"),
    mavlink.MAV_CMD_INJECT_FAILURE: Command(
        {1: Param("failure unit"), 2: Param("failure type"), 3: Param("instance"),
         4: Param("effectiveness", nan="by the failure type"), 5: Param("start s", nan="now", default=0.0)},
        "_inject_failure", "relay a rotor fault to the plant (refused unless SYS_FAILURE_EN is 1, or for a later start)"),
}


def commands_text() -> str:
    """One line per supported command: its name and number, and what it does."""
    return "\n".join(f"{command_name(c)} ({c}): {cmd.does}" for c, cmd in COMMANDS.items())


#: the commands whose params 5, 6 are a position (COMMAND_INT x, y: degE7 in a global frame)
POSITION_COMMANDS = frozenset(c for c, cmd in COMMANDS.items() if 5 in cmd.params and cmd.params[5].unset_only)
_GLOBAL_FRAMES = frozenset((mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT,
                            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))


def command_name(command: int) -> str:
    """The command's name without ``MAV_CMD_`` (its number if the dialect has none)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


def command_int_params(m) -> tuple[list | None, str]:
    """(params 1..7 of a COMMAND_INT read as COMMAND_LONG's, '') or (None, why refused)."""
    if m.command in POSITION_COMMANDS:
        if m.frame not in _GLOBAL_FRAMES:
            return None, f"{command_name(m.command)} refused: frame {m.frame} (global frames 0, 3, 5, 6 only)"
        xy = [math.nan if c in (0, INT32_MAX) else c * 1e-7 for c in (m.x, m.y)]
    else:
        xy = [float(m.x), float(m.y)]
    return [m.param1, m.param2, m.param3, m.param4, *xy, m.z], ""


def read_params(command: int, values) -> tuple[list | None, str]:
    """The parameters ``values`` (params 1..7) of a supported ``command`` as it takes them (NaN
    replaced where :data:`COMMANDS` gives it a meaning), and '', or (None, why refused)."""
    out = [float(x) for x in values]
    for i, p in COMMANDS[command].params.items():
        x = out[i - 1]
        if math.isfinite(x):
            if p.unset_only and x != 0.0:
                return None, f"{command_name(command)} refused: param{i} ({p.name}) {x:g}: no global position, " \
                             "NaN or 0 only"
            continue
        if math.isnan(x) and (p.nan is not None or p.unset_only):
            out[i - 1] = p.default
            continue
        return None, f"{command_name(command)} refused: param{i} ({p.name}) {'NaN' if math.isnan(x) else 'infinite'}"
    return out, ""
