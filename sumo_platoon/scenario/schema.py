"""The scenario schema: one frozen dataclass per TOML table, one field per key.

Every key is declared once, as a field whose metadata is a :class:`Key`
(default or :data:`REQUIRED`, the check of its value, unit, meaning); its type
is the field's annotation.  The loader (:mod:`sumo_platoon.scenario.loader`)
checks a file against these declarations and builds the objects; the
reference documentation is generated from them.  Nothing else in the package
states a default of a scenario key: code that needs one reads it from here
(:func:`default`).
"""
from __future__ import annotations

import math
import types
import typing
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, Callable

from ..control.law import DECAY_LAWS
from .sumocfg import check_sumo_options


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: The default of a key that a scenario must give.
REQUIRED: Any = _Required()


@dataclass(frozen=True)
class Refusal:
    """Where a key cannot act: the loader refuses it there with ``why``.

    It applies to a key given in the file whose value is not its default, or, with ``when``, whenever
    ``when(value, tables)`` is true (``tables``: every table's checked values, defaults filled in); ``case``
    says when in the reference (``with model = "paper"``).
    """

    why: str
    when: Callable[[Any, dict], bool] | None = None
    case: str = ""

    def applies(self, value, default, tables: dict) -> bool:
        return self.when(value, tables) if self.when is not None else value != default


@dataclass(frozen=True)
class Key:
    """What a scenario key accepts: default (or :data:`REQUIRED`), check, unit, meaning; and, for the keys of how
    a vehicle is driven, where it cannot act: in the scenario's platoons (``platoons``) or in the automated
    traffic of ``[automation]`` (``traffic``), a :class:`Refusal` or None (it acts)."""

    default: Any = REQUIRED
    check: Callable[[Any], str | None] | None = None
    unit: str = ""
    doc: str = ""
    platoons: Refusal | None = None
    traffic: Refusal | None = None


def key(default: Any = REQUIRED, check=None, unit: str = "", doc: str = "", *, platoons: Refusal | None = None,
        traffic: Refusal | None = None):
    """A dataclass field declaring one scenario key."""
    k = Key(default, check, unit, doc, platoons, traffic)
    if default is REQUIRED:
        return field(default=None, metadata={"key": k})
    return field(default=default, metadata={"key": k})


# --- checks: a value in, an explanation of what is allowed out (None: fine) ---------------------
def positive(v):
    return None if v > 0 and math.isfinite(v) else "must be a finite number > 0"


def non_negative(v):
    return None if v >= 0 and math.isfinite(v) else "must be a finite number >= 0"


def finite(v):
    return None if math.isfinite(v) else "must be a finite number"


# what each check allows, in the words of the reference documentation
positive.rule, non_negative.rule, finite.rule = "> 0", ">= 0", "finite"


def one_of(*choices):
    def check(v):
        return None if v in choices else "must be one of " + ", ".join(f'"{c}"' for c in choices)
    check.choices = choices
    check.rule = ", ".join(f'"{c}"' for c in choices)
    return check


def at_least(lo):
    def check(v):
        return None if v >= lo else f"must be >= {lo}"
    check.rule = f">= {lo}"
    return check


def between(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be between {lo} and {hi}"
    check.rule = f"{lo:g} to {hi:g}"
    return check


def up_to(hi):
    """A finite number > 0 and <= hi (a gain, a scale: beyond hi it makes no physical sense)."""
    def check(v):
        return None if 0 < v <= hi else f"must be a number > 0 and <= {hi:g}"
    return check


def at_most(hi):
    """A finite number >= 0 and <= hi (a delay, a lag, a noise)."""
    def check(v):
        return None if 0 <= v <= hi else f"must be a number >= 0 and <= {hi:g}"
    return check


#: SUMO keeps its seed in a C int.
SUMO_SEED_RANGE = (-2**31, 2**31 - 1)
#: [s] SUMO's time resolution: a detector period below it is 0 to SUMO.
SUMO_TIME_STEP = 0.001
#: [m/s] the fastest a platoon may start or be told to drive: beyond any road vehicle.
MAX_SPEED = 200.0
#: [1/s] the fastest decay a gain may ask for (a time constant of 1 ms).
MAX_GAIN = 1000.0
#: [s] the longest sensor delay or actuator lag.
MAX_DELAY = 60.0
#: [m/s^2] the hardest braking a scenario may assume (beyond a crash test's).
MAX_DECEL = 1000.0


def headway_ok(v):
    # below 10 ms the spacing law u = e2/T outruns any step SUMO takes; beyond 100 s it is no platoon
    return None if 0.01 <= v <= 100 else "must be a number >= 0.01 and <= 100"


def period_ok(v):
    return None if SUMO_TIME_STEP <= v <= 1e7 else f"must be a number >= {SUMO_TIME_STEP} (SUMO's time step) and <= 1e7"


def step_length_ok(v):
    # SUMO keeps time in whole milliseconds
    if not (0 < v <= 60 and math.isfinite(v)):
        return "must be a number > 0 and <= 60"
    if abs(v * 1000 - round(v * 1000)) > 1e-6:
        return "must be a whole number of milliseconds (SUMO's time resolution)"
    return None


def sumo_id(v):
    if not v or not all(c.isalnum() or c in "_-" for c in v) or not v.isascii():
        return "must be a non-empty ASCII name of letters, digits, '_' or '-'"
    return None


def nonempty_str_list(v):
    if not v:
        return "must list at least one edge id"
    if not all(isinstance(s, str) and s for s in v):
        return "must be a list of non-empty strings (edge ids)"
    return None


def edge_id(v):
    return None if v.strip() else "must be a non-empty edge id"


def file_list(v):
    if not all(isinstance(s, str) and s for s in v):
        return "must be a list of file names (strings)"
    return None


def law_name(v):
    # importing it is the loader's part (it reports a module that cannot be imported)
    module, sep, function = v.partition(":")
    if not (sep and module and function and all(p.isidentifier() for p in module.split("."))
            and function.isidentifier()):
        return 'must name a function as "package.module:function"'
    return None


def time_window(v):
    if not (len(v) == 2 and all(isinstance(w, (int, float)) and not isinstance(w, bool) for w in v)
            and v[0] < v[1]):
        return "must be [begin, end] in s with begin < end"
    return None


step_length_ok.rule = "> 0 and <= 60, whole milliseconds"
sumo_id.rule = "letters, digits, _ and - (ASCII)"
nonempty_str_list.rule = "at least one edge id"
edge_id.rule = "an edge id of the network"
file_list.rule = "file names"
law_name.rule = '"package.module:function"'
time_window.rule = "[begin, end], begin < end"


#: Who may drive a platoon: the paper's law, or one of SUMO's car-following models
#: (:data:`sumo_platoon.sumo.prepare.models.SUMO_MODELS` has one entry for each name after "paper").
MODELS = ("paper", "krauss", "idm", "eidm", "acc", "cacc", "cc")


# --- the tables ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimulationTable:
    """``[simulation]``: time and how SUMO runs."""

    step_length: float = key(0.1, step_length_ok, "s", "SUMO step length")
    begin: float = key(0.0, between(0.0, 1e7), "s",
                       "SUMO's begin time: the platoon departs then (a .sumocfg's begin unless the scenario sets it)")
    end: float = key(REQUIRED, between(0.001, 1e7), "s", "simulation end time")
    integrator: str = key("euler", one_of("euler", "ballistic"), "",
                          "SUMO position update: euler (x += v_new*dt) or ballistic")
    seed: int = key(42, between(*SUMO_SEED_RANGE), "", "SUMO random seed (a C int)")
    on_vehicle_lost: str = key("continue", one_of("continue", "stop"), "",
                               "what a platoon vehicle that leaves SUMO without arriving does to the run")
    on_collision: str = key("continue", one_of("continue", "stop"), "",
                            "what a physical contact between vehicles does to the run")


@dataclass(frozen=True)
class NetworkTable:
    """``[network]``: an existing ``.net.xml``, plain nodes and edges for netconvert, or a SUMO configuration."""

    sumocfg: str | None = key(None, None, "",
                              "a SUMO configuration (.sumocfg): its net, route and additional files, begin, end, "
                              "step length, seed and processing options, wherever the scenario does not set them")
    net: str | None = key(None, None, "", "existing .net.xml (relative to the scenario file)")
    nodes: str | None = key(None, None, "", "plain SUMO nodes XML for netconvert")
    edges: str | None = key(None, None, "", "plain SUMO edges XML for netconvert")


@dataclass(frozen=True)
class RouteTable:
    """``[route]``: the platoons' route (a scenario of ``[automation]`` alone may leave it out: each automated
    vehicle drives its own route)."""

    edges: tuple[str, ...] = key(REQUIRED, nonempty_str_list, "", "edge ids in driving order")


@dataclass(frozen=True)
class PerturbationTable:
    """One entry of ``[platoon] perturbations``."""

    vehicle: int = key(REQUIRED, at_least(1), "", "1-based vehicle index (1 = leader)")
    dx: float = key(0.0, finite, "m", "added to the vehicle's initial position (+ is forward)")
    dv: float = key(0.0, finite, "m/s", "added to the vehicle's initial speed")


@dataclass(frozen=True)
class PlatoonTable:
    """``[platoon]``, or one entry of ``[[platoons]]``: who drives, where they start, who they follow."""

    id: str = key("platoon", sumo_id, "", "prefix of the SUMO vehicle ids (<id>.1 is the leader)")
    vehicles: int = key(REQUIRED, between(1, 100_000), "", "number of vehicles n")
    time_headway: float = key(REQUIRED, headway_ok, "s", "constant time headway T")
    speed: float | None = key(None, at_most(MAX_SPEED), "m/s",
                              "initial speed of every vehicle; omitted: each starts on the target curve, at v_d(x)")
    leader_position: float = key(REQUIRED, finite, "m", "leader's front bumper along the route")
    lane: int = key(0, at_least(0), "", "lane index on the route's edges")
    vehicle_length: float = key(5.0, positive, "m", "vehicle length")
    perturbations: tuple[PerturbationTable, ...] = key((), None, "", "list of {vehicle, dx, dv} tables")
    leader: str = key("platoon", one_of("platoon", "radar"), "",
                      "who each member follows: the member ahead, or SUMO's vehicle ahead within sensor_range")
    sensor_range: float = key(150.0, positive, "m", "radar range (leader = \"radar\")")
    change_lanes: bool = key(False, None, "",
                             "let the platoon move, as a whole, off a lane that ends or is closed on the route")
    move_before: float = key(400.0, positive, "m",
                             "how far before the end of a closed lane the platoon may start its move")
    move_decel: float = key(4.5, up_to(MAX_DECEL), "m/s^2",
                            "braking the platoon may use to wait for a gap before a closed lane's end, "
                            "and that the gap check assumes for everybody")
    safety_decel: float | None = key(None, at_most(MAX_DECEL), "m/s^2",
                                     "collision-avoidance speed cap (0: off); omitted: 9 with the radar, off otherwise")

    def vehicle_ids(self) -> list[str]:
        """SUMO ids of the members, leader first: ``<id>.1`` ... ``<id>.n``."""
        return [f"{self.id}.{i + 1}" for i in range(self.vehicles)]


# --- where a key of how a vehicle is driven cannot act (docs/reference/keys.md) ----------------------------
def _paper(tables: dict) -> bool:
    return tables["controller"]["model"] == "paper"


_TRAFFIC_MODEL = Refusal("the law drives the automated vehicles: model must be \"paper\" (SUMO's own models drive "
                         "the other vehicles)")
_TRAFFIC_SPACING_LAW = Refusal("an automated vehicle closes a gap at most catch_up_speed faster than the vehicle "
                               "ahead: with [automation] spacing_law is \"saturated\" (omitted) or \"tanh\"",
                               when=lambda v, t: v == "linear", case='= "linear"')
_TRAFFIC_SPACING_SCALE = Refusal("the automated vehicles' spacing scale is [automation] catch_up_speed / "
                                 "spacing_gain: set catch_up_speed")
_TRAFFIC_STEP_EXACT = Refusal("the step-exact update solves along one platoon's profile; the automated vehicles "
                              "drive the plain update")
_TRAFFIC_OVERRIDES = Refusal("overrides name vehicles by their place in a [platoon]; an automated vehicle has none")
_PLATOONS_ACTION_STEP = Refusal("only SUMO's models decide at an action step; the paper's law decides every step "
                                "([sensor] delay is its reaction time)",
                                when=lambda v, t: v is not None and _paper(t), case='with model = "paper"')
_TRAFFIC_ACTION_STEP = Refusal("the automated vehicles drive by the paper's law, which decides every step ([sensor] "
                               "delay is its reaction time)")
_PLATOONS_EQUILIBRIUM = Refusal("the paper's law starts on its target curve; equilibrium is where one of SUMO's "
                                "models starts", when=lambda v, t: v == "equilibrium" and _paper(t),
                                case='with model = "paper"')
_TRAFFIC_INITIAL_STATE = Refusal("SUMO inserts the automated vehicles: they start where and as fast as SUMO puts "
                                 "them")
_TRAFFIC_LIMIT_CHANGE = Refusal("the automated vehicles' v_d moves to a rebuilt profile at once")


@dataclass(frozen=True)
class ProfileTable:
    """``[profile]``: how the lane limits become v_d(x)."""

    ramp_length: float = key(500.0, non_negative, "m", "length of the ramp replacing each limit change")
    limit_change_time: float = key(0.0, non_negative, "s",
                                   "time over which v_d moves to a profile rebuilt after a limit change (0: at once)",
                                   traffic=_TRAFFIC_LIMIT_CHANGE)


def _law_doc(err: str) -> str:
    return (f"decay law of the {err} error: linear -k*e, saturated -k*clip(e, -e0, e0), "
            "tanh -k*e0*tanh(e/e0)")


@dataclass(frozen=True)
class LawOverrideTable:
    """One entry of ``[controller] overrides``: law settings of one vehicle (omitted keys: the table's)."""

    vehicle: int = key(REQUIRED, at_least(1), "", "1-based vehicle index (1 = leader)")
    speed_law: str | None = key(None, one_of(*DECAY_LAWS), "", _law_doc("speed"))
    speed_gain: float | None = key(None, up_to(MAX_GAIN), "1/s", "decay rate k of the speed error near 0")
    speed_scale: float | None = key(None, up_to(1000.0), "m/s", "e0 of the saturated/tanh speed law")
    spacing_law: str | None = key(None, one_of(*DECAY_LAWS), "", _law_doc("spacing"))
    spacing_gain: float | None = key(None, up_to(MAX_GAIN), "1/s", "decay rate k of the spacing error near 0")
    spacing_scale: float | None = key(None, up_to(1000.0), "m", "e0 of the saturated/tanh spacing law")


@dataclass(frozen=True)
class ControllerTable:
    """``[controller]``: who drives the platoon and, for the paper's law, its settings."""

    model: str = key("paper", one_of(*MODELS), "", "who drives the platoon", traffic=_TRAFFIC_MODEL)
    law: str | None = key(None, law_name, "",
                          'your own law instead of the paper\'s: "package.module:function" with the signature of '
                          "switched_feedback (arrays in, accelerations and branch codes out)")
    speed_law: str = key("linear", one_of(*DECAY_LAWS), "", _law_doc("speed"))
    speed_gain: float = key(1.0, up_to(MAX_GAIN), "1/s", "decay rate k of the speed error near 0")
    speed_scale: float = key(1.0, up_to(1000.0), "m/s",
                             "e0 of the saturated/tanh speed law (the rate saturates at k*e0)")
    spacing_law: str | None = key(None, one_of(*DECAY_LAWS), "",
                                  _law_doc("spacing") + "; omitted: linear in the platoons (the paper's), saturated "
                                  "for the automated vehicles (a member catches up at catch_up_speed at most)",
                                  traffic=_TRAFFIC_SPACING_LAW)
    spacing_gain: float = key(1.0, up_to(MAX_GAIN), "1/s", "decay rate k of the spacing error near 0")
    spacing_scale: float = key(1.0, up_to(1000.0), "m",
                               "e0 of the saturated/tanh spacing law (the rate saturates at k*e0)",
                               traffic=_TRAFFIC_SPACING_SCALE)
    spacing_policy: str = key("paper", one_of("paper", "standstill"), "",
                              "paper: x_ahead - x = T*v front to front; standstill: gap = s0 + T*v bumper to bumper "
                              "(the detectors' prediction follows it)")
    standstill_distance: float = key(2.0, non_negative, "m", "s0 of the standstill policy")
    discretization: str = key("plain", one_of("plain", "step_exact"), "",
                              "plain: setSpeed(v + u*dt); step_exact: the active error lands on its law's "
                              "exact value after one step of SUMO's position update",
                              traffic=_TRAFFIC_STEP_EXACT)
    overrides: tuple[LawOverrideTable, ...] = key((), None, "",
                                                  "list of {vehicle, <law key> = value} tables for single vehicles",
                                                  traffic=_TRAFFIC_OVERRIDES)
    action_step_length: float | None = key(None, up_to(MAX_DELAY), "s",
                                           "SUMO's models only: how often the driver decides, their reaction "
                                           "time (vType actionStepLength, a whole number of steps); omitted: "
                                           "every step",
                                           platoons=_PLATOONS_ACTION_STEP, traffic=_TRAFFIC_ACTION_STEP)
    initial_state: str = key("shared", one_of("shared", "equilibrium"), "",
                             "shared: every model starts from the paper's initial state; equilibrium: a SUMO "
                             "model starts on its own steady-state gap at the same speed (measured by a "
                             "two-vehicle SUMO run)",
                             platoons=_PLATOONS_EQUILIBRIUM, traffic=_TRAFFIC_INITIAL_STATE)


@dataclass(frozen=True)
class ActuatorTable:
    """``[actuator]``: limits and lag between the command and the applied acceleration."""

    max_accel: float | None = key(None, positive, "m/s^2", "acceleration limit (omitted: none)")
    max_decel: float | None = key(None, positive, "m/s^2", "braking limit, a positive number (omitted: none)")
    lag: float = key(0.0, at_most(MAX_DELAY), "s", "time constant tau of a first-order actuator lag (0: none)")


@dataclass(frozen=True)
class SensorTable:
    """``[sensor]``: noise and delay of what the law measures."""

    gap_noise: float = key(0.0, at_most(1000.0), "m", "standard deviation of the measured gap")
    speed_noise: float = key(0.0, at_most(1000.0), "m/s", "standard deviation of the measured speeds")
    delay: float = key(0.0, at_most(MAX_DELAY), "s", "measurement delay (rounded to whole steps)")
    seed: int = key(0, at_least(0), "", "seed of the sensor noise (an integer >= 0)")
    compensation: str = key("none", one_of("none", "predictor"), "",
                            "none: the law acts on the measurements; predictor: on the present predicted from "
                            "them (own past commands through the actuator model, the predecessor by a Kalman "
                            "filter or the commands it sent over V2V)")
    jerk_psd: float = key(1.0, non_negative, "m^2/s^5",
                          "the filter's model of the predecessor: spectral density of its jerk")
    model_accel_psd: float = key(1e-4, non_negative, "m^2/s^3",
                                 "the filter's model of the own vehicle: spectral density of the acceleration "
                                 "the actuator model misses (larger: more robust to a wrong lag, less exact)")


@dataclass(frozen=True)
class V2VTable:
    """``[v2v]``: each vehicle's command sent to its follower, for the predictor (needs compensation)."""

    enabled: bool = key(False, None, "", "send every vehicle's command to its follower")
    rate: float = key(10.0, positive, "Hz", "messages per second")
    latency: float = key(0.1, at_most(MAX_DELAY), "s", "transmission latency (at least one step)")
    loss_rate: float = key(0.0, between(0.0, 0.999), "", "long-run share of messages lost (Gilbert-Elliott)")
    burst_length: float = key(1.0, at_least(1.0), "messages", "mean number of messages lost in a row")
    seed: int = key(0, at_least(0), "", "seed of the losses (an integer >= 0)")


@dataclass(frozen=True)
class TrafficTable:
    """``[traffic]``: everything on the road besides the platoons (SUMO's own files)."""

    routes: tuple[str, ...] = key((), file_list, "",
                                  "SUMO route files with background vehicles or flows, any SUMO model")
    additional: tuple[str, ...] = key((), file_list, "",
                                      "SUMO additional files (variable speed signs, detectors, ...)")


def str_list(v):
    if not all(isinstance(s, str) and s for s in v):
        return "must be a list of non-empty strings (SUMO ids)"
    return None


str_list.rule = "SUMO ids"


@dataclass(frozen=True)
class AutomationTable:
    """``[automation]``: which vehicles of the scenario's own traffic the law drives, and how their platoons form.

    A departing vehicle is a candidate when its vType is one of ``vtypes`` and it comes from one of ``flows``
    (either omitted: any); a candidate is automated with probability ``share`` (omitted: every one), and
    then gets the vType ``vtype`` (omitted: a copy of its own).  The law's gains are those of
    ``[controller]``; the spacing law is saturated so that a member catches up at ``catch_up_speed`` at most.
    """

    vtypes: tuple[str, ...] = key((), str_list, "", "the vTypes whose vehicles are candidates (omitted: any)")
    share: float | None = key(None, between(0.0, 1.0), "",
                              "each departing candidate is automated with this probability (omitted: every one)")
    flows: tuple[str, ...] | None = key(None, str_list, "", "the flows whose vehicles are candidates (omitted: any)")
    seed: int = key(0, at_least(0), "", "seed of the draw (an integer >= 0)")
    vtype: str | None = key(None, None, "",
                            "the vType an automated vehicle gets; omitted: with share, a copy of its own named "
                            "<vType>@auto, else its own")
    time_headway: float = key(1.0, headway_ok, "s", "T: a platoon member's time headway to the member ahead")
    head_headway: float = key(2.0, headway_ok, "s",
                              "a platoon head's time headway to the vehicle ahead (it follows that one only "
                              "when closer)")
    catch_up_speed: float = key(2.0, up_to(MAX_SPEED), "m/s",
                                "the most a member drives faster than the vehicle ahead to close a gap")
    cut_in_decel: float = key(3.0, up_to(MAX_DECEL), "m/s^2",
                              "the law's hardest braking (a cut-in); only the safety cap brakes harder")
    max_accel: float = key(2.6, up_to(MAX_DECEL), "m/s^2", "the law's largest acceleration")
    safety_decel: float = key(4.5, up_to(MAX_DECEL), "m/s^2",
                              "braking the safety cap assumes for the vehicle and the one ahead")
    min_gap: float = key(2.0, at_most(1000.0), "m", "bumper gap the safety cap keeps behind a stopped vehicle")
    sensor_range: float = key(150.0, positive, "m", "how far ahead an automated vehicle sees")
    join_distance: float = key(100.0, positive, "m", "a head joins the automated vehicle ahead within this gap")
    split_distance: float = key(150.0, positive, "m", "a member leaves its platoon beyond this gap")
    max_size: int = key(10, between(1, 100_000), "", "most vehicles in a platoon")
    route_lookahead: float = key(500.0, at_most(1e6), "m",
                                 "how far two routes must go on together for their vehicles to be in one platoon")
    lc_mode: int = key(1621, between(0, 4095), "", "SUMO's lane-change mode of the automated vehicles")
    speed_mode: int = key(25, between(0, 63), "",
                          "SUMO's speed mode of the automated vehicles (25: SUMO's safe speed, right of way and red "
                          "lights kept; its acceleration limits off)")
    cooperative_merge: bool = key(False, None, "",
                                  "lane changers may merge in front of an automated vehicle with one step's gap "
                                  "(SUMO's tau of one step) and the law opens the gap behind them; false: they "
                                  "need the gap a human driver of its vType would need (its vType's tau)")
    log: bool = key(True, None, "", "log the automated vehicles' trajectories")


@dataclass(frozen=True)
class SafetyTable:
    """``[safety]``: the assumptions of the safety measures every run reports (docs/safety.md).

    RSS's safe distance (Shalev-Shwartz, Shammah and Shashua 2017): the follower accelerates at most
    ``accel_max`` for ``response_time``, then brakes at least ``brake_min``; the vehicle ahead brakes at most
    ``brake_max``.  The defaults are the paper's setting (the law answers at the next step of 0.1 s) and
    SUMO's default passenger vType (accel 2.6, decel 4.5, emergencyDecel 9 m/s^2).
    """

    response_time: float = key(0.1, at_most(10.0), "s",
                               "RSS's response time rho: how long the follower may still accelerate")
    accel_max: float = key(2.6, at_most(MAX_DECEL), "m/s^2",
                           "RSS: the follower's largest acceleration during the response time")
    brake_min: float = key(4.5, up_to(MAX_DECEL), "m/s^2",
                           "RSS: the braking the follower applies at least after the response time")
    brake_max: float = key(9.0, up_to(MAX_DECEL), "m/s^2", "RSS: the hardest the vehicle ahead may brake")
    ttc_threshold: float = key(1.5, up_to(60.0), "s",
                               "a vehicle-step with its time to collision below this counts as a conflict")
    look_ahead: float = key(150.0, up_to(10_000.0), "m",
                            "how far ahead of a platoon's head SUMO's leader is looked for (automated vehicles "
                            "of [automation]: their sensor_range)")


def accel_ok(v):
    return None if -MAX_DECEL <= v <= MAX_DECEL else f"must be a number between {-MAX_DECEL:g} and {MAX_DECEL:g}"


accel_ok.rule = f"{-MAX_DECEL:g} to {MAX_DECEL:g}"


@dataclass(frozen=True)
class SegmentTable:
    """One entry of a motion's ``segments``: from SUMO time ``at`` on, the acceleration ``accel`` (until the next
    entry's ``at``)."""

    at: float = key(REQUIRED, between(0.0, 1e7), "s", "SUMO time the segment starts")
    accel: float = key(REQUIRED, accel_ok, "m/s^2", "acceleration from then on (negative: braking)")


@dataclass(frozen=True)
class MotionKeys:
    """The keys of a speed profile in time, shared by ``[script]`` and ``[[scripted]]``
    (:mod:`sumo_platoon.control.script`).

    The speed is the start speed plus the integral of ``segments``' accelerations (0 before the first
    entry), held at 0 once it gets there, plus a sinusoid of ``sine_amplitude`` from ``sine_start`` on.
    """

    segments: tuple[SegmentTable, ...] = key((), None, "",
                                             "list of {at, accel} tables: a piecewise-constant acceleration in "
                                             "time, in increasing at; the speed stops at 0")
    sine_amplitude: float = key(0.0, at_most(MAX_SPEED), "m/s",
                                "amplitude of a sinusoidal speed on top of the segments' (0: none)")
    sine_frequency: float = key(0.2, up_to(100.0), "Hz", "frequency of that sinusoid")
    sine_start: float = key(0.0, between(0.0, 1e7), "s", "SUMO time the sinusoid starts (rising from 0)")
    sine_cycles: float | None = key(None, up_to(1e7), "",
                                    "cycles of the sinusoid (omitted: until the end of the run)")


@dataclass(frozen=True)
class ScriptTable(MotionKeys):
    """``[script]``: the platoon's leader drives a speed profile in time instead of being driven by the law or by
    SUMO's model (a test's braking or oscillating leader).  It starts at its initial speed; its followers drive
    as the scenario says."""

    platoon: str | None = key(None, sumo_id, "", "the platoon whose leader drives it (omitted: the first)")


@dataclass(frozen=True)
class ScriptedTable(MotionKeys):
    """One entry of ``[[scripted]]``: a vehicle of its own on the route that drives a speed profile in time and
    may change lanes once (a cut-in, a cut-out, a stopped car); nobody controls it, SUMO checks nothing of it."""

    id: str | None = key(None, sumo_id, "", "its SUMO id (omitted: scripted.<n>, n counting from 1)")
    position: float = key(REQUIRED, finite, "m", "its front bumper along the route at the start")
    lane: int = key(0, at_least(0), "", "lane index on the route's edges at the start")
    speed: float = key(REQUIRED, at_most(MAX_SPEED), "m/s", "its speed at the start")
    length: float = key(5.0, positive, "m", "vehicle length")
    change_lane: int | None = key(None, at_least(0), "", "the lane index it changes to (omitted: it keeps its lane)")
    change_at: float = key(0.0, between(0.0, 1e7), "s", "the change starts at this SUMO time at the earliest")
    gap_to: str | None = key(None, None, "",
                             "with change_gap: the vehicle (a platoon member or a scripted one) whose gap it waits for")
    change_gap: float | None = key(None, finite, "m",
                                   "the change starts once the bumper gap between it and gap_to is at most this")
    lateral_speed: float = key(2.0, up_to(20.0), "m/s",
                               "its lateral speed while it changes lanes (SUMO's continuous lane change, maxSpeedLat)")


@dataclass(frozen=True)
class OutputTable:
    """``[output]``: what the run folder holds."""

    parquet: bool = key(True, None, "", "write trajectories.parquet (false, or no pyarrow: trajectories.csv instead)")
    log_every: int = key(1, at_least(1), "", "log every k-th step")
    vehicles: tuple[int, ...] | None = key(None, None, "", "1-based indices of the vehicles to log (omitted: all)")
    csv: bool = key(False, None, "", "also write trajectories.csv (several times the size and time of Parquet; "
                                     "sumo-platoon export RUN --csv writes it afterwards)")
    fcd: str = key("none", one_of("none", "platoon", "all"), "",
                   "SUMO's own fcd-output into fcd.xml: of the platoon vehicles, of every vehicle, or none")


@dataclass(frozen=True)
class DetectorTable:
    """One entry of ``[detectors] list``."""

    id: str | None = key(None, sumo_id, "", "detector id (default: <kind>_<n>)")
    position: float = key(REQUIRED, finite, "m", "route position, or with 'edge' the position along that edge; "
                                                  "E2: where the detector begins")
    edge: str | None = key(None, edge_id, "", "the edge the detector lies on (needed without [route]; omitted: "
                                              "the route)")
    lane: int = key(0, at_least(0), "", "lane index on 'edge'")
    kind: str = key("E1", one_of("E1", "E2"), "", "E1 induction loop or E2 lane-area detector")
    length: float | None = key(None, positive, "m", "E2 length (default [detectors] e2_length rule)")
    period: float | None = key(None, period_ok, "s",
                               "aggregation period (default [detectors] e1_period / e2_period)")
    window: tuple[float, ...] | None = key(None, time_window, "s",
                                           "[begin, end] of the validation window (default: the platoon's passage)")


@dataclass(frozen=True)
class DetectorsTable:
    """``[detectors]``: SUMO's detectors along the route and the steady-state check."""

    enabled: bool = key(True, None, "", "place SUMO detectors and validate the steady state")
    list: tuple[DetectorTable, ...] = key((), None, "",
                                          "detectors {position, kind, length, period, window, id}; "
                                          "empty: the default set")
    e1_period: float | None = key(None, period_ok, "s", "E1 aggregation period (default 10*T)")
    e2_period: float | None = key(None, period_ok, "s", "E2 aggregation period (default T)")
    e2_length: float | None = key(None, positive, "m", "E2 length (default a whole number of spacings T*v_d)")
    flow_tolerance: float = key(0.01, positive, "", "relative flow error that passes")
    density_tolerance: float = key(0.02, positive, "", "relative density error that passes")


@dataclass(frozen=True)
class SumoTable:
    """``[sumo]``: more of SUMO's own command-line options."""

    options: tuple[str, ...] = key((), check_sumo_options, "",
                                   'more SUMO options, e.g. ["--threads", "2", "--emission-output", "em.xml"] '
                                   "(those the run sets itself are refused)")


#: The scenario's tables, in the order of a scenario file; ``platoon`` also stands for ``[[platoons]]``.
TABLES: dict[str, type] = {
    "simulation": SimulationTable, "network": NetworkTable, "route": RouteTable, "platoon": PlatoonTable,
    "profile": ProfileTable, "controller": ControllerTable, "actuator": ActuatorTable, "sensor": SensorTable,
    "v2v": V2VTable, "traffic": TrafficTable, "automation": AutomationTable, "safety": SafetyTable,
    "script": ScriptTable, "scripted": ScriptedTable, "output": OutputTable,
    "detectors": DetectorsTable, "sumo": SumoTable,
}

#: Tables a scenario may leave out altogether (their object is then None).
OPTIONAL_TABLES = ("automation", "script")

#: Tables written as arrays of tables (``[[scripted]]``), each entry with the table's keys; left out: none.
ARRAY_TABLES = ("scripted",)

#: The tables of scripted vehicles act or are refused as a whole (docs/reference/keys.md): in a scenario with
#: platoons, and in one of automated traffic alone; a :class:`Refusal` or None (it acts there).
SCRIPT_TABLES: dict[str, tuple[Refusal | None, Refusal | None]] = {
    "script": (None, Refusal("drives a platoon's leader: the scenario needs a [platoon]")),
    "scripted": (None, None),
}

#: Tables whose list-of-files keys are resolved relative to the scenario file.
FILE_LIST_KEYS = {"traffic": ("routes", "additional")}


# --- reading the declarations ----------------------------------------------------------------------
@dataclass(frozen=True)
class KeySpec:
    """A declared key with what its annotation says: the TOML type, optional, nested table."""

    name: str
    key: Key
    type: type               # float, int, str, bool or list
    optional: bool           # None is allowed
    table: type | None       # the dataclass of a list of tables (perturbations, overrides, detectors)
    element: type | None = None   # the type of a list's values (str, int, float)


_SPECS: dict[type, dict[str, KeySpec]] = {}


def keys_of(table: type) -> dict[str, KeySpec]:
    """The keys of a table class, in declaration order."""
    if table not in _SPECS:
        hints = typing.get_type_hints(table)
        out = {}
        for f in fields(table):
            if "key" not in f.metadata:
                continue
            hint, optional = hints[f.name], False
            if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
                args = [a for a in typing.get_args(hint) if a is not type(None)]
                optional, hint = True, args[0]
            nested = element = None
            if typing.get_origin(hint) is tuple:
                element = typing.get_args(hint)[0]
                nested = element if hasattr(element, "__dataclass_fields__") else None
                hint = list
            out[f.name] = KeySpec(f.name, f.metadata["key"], hint, optional, nested, element)
        _SPECS[table] = out
    return _SPECS[table]


def default(table: type, name: str):
    """The declared default of one key (what code outside the schema uses instead of repeating it)."""
    value = keys_of(table)[name].key.default
    if value is REQUIRED or value is MISSING:
        raise KeyError(f"{table.__name__}.{name} has no default: it is required")
    return value
