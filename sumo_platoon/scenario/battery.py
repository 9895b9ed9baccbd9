"""The standard test battery's scenarios: each test of the field's sources as a short scenario of ours.

Each :class:`BatteryCase` is one scenario of a test (a test may have variants: CCRb's gaps and braking),
with its source, its pass criterion and how it is judged.  :func:`case_scenario` writes it for one
controller's start (its time headway and spacing policy); :func:`road_files` the straight two-lane road it drives on, at the case's speed
limit.  Pure: nothing here touches the disk or SUMO (``sumo-platoon battery``,
:mod:`sumo_platoon.experiments.battery`, writes and runs them).

The leaders and the other cars are scripted (``[script]``, ``[[scripted]]``): their motion is the test's,
exactly.  The vehicles under test start on their own steady state where the source says nothing else (T*v
apart at the test's speed), where the source fixes a gap (CCRb) at that gap.  Every case runs at 0.1 s
steps with the collision and safety measures of every run.
"""
from __future__ import annotations

from dataclasses import dataclass, field

#: [m] the road: one straight edge of two lanes; where the platoon's leader starts on it.
ROAD_LENGTH_M = 5000.0
LEADER_START_M = 800.0
#: [m] every vehicle's length (SUMO's passenger car).
VEHICLE_LENGTH_M = 5.0
#: [s] the simulation step of every case.
STEP_S = 0.1
#: Vehicles in the platoon of the platoon tests (Plexe's examples drive 4 to 8).
PLATOON_SIZE = 8


def kmh(speed_kmh: float) -> float:
    """[m/s] a speed in km/h, to the 2 decimals SUMO keeps of a lane's limit (a vehicle at the limit is then
    exactly at it)."""
    return round(speed_kmh / 3.6, 2)


# judging kinds: how a case's run is turned into a verdict (sumo_platoon.experiments.battery)
NO_COLLISION = "no_collision"      # pass: no contact of a tested vehicle; margin: smallest bumper gap [m]
STRING = "string"                  # pass: no contact and no growth of the oscillation down the platoon
CUT_IN = "cut_in"                  # pass: no worse than the regulation's reference braking from the lane entry


@dataclass(frozen=True)
class BatteryCase:
    """One scenario of the battery."""

    name: str                 # the case's id (a folder name)
    test: str                 # the test it belongs to
    source: str               # where its figures come from
    criterion: str            # the pass criterion, in words
    judge: str                # NO_COLLISION, STRING or CUT_IN
    speed: float              # [m/s] the speed the vehicles under test start at
    limit: float              # [m/s] the road's speed limit (v_d of the law, the cruise speed of SUMO's models)
    end: float                # [s] simulation end
    vehicles: int = PLATOON_SIZE
    script: dict | None = None           # the platoon leader's motion ([script]); None: the leader is tested too
    scripted: tuple = ()                 # [[scripted]] vehicles, positions relative to the leader's start
    gap: float | None = None             # [m] the first follower's bumper gap at the start (None: T*v)
    radar: bool = False                  # the tested vehicles must see cars that are not members (a law's radar)
    window: tuple[float, float] | None = None   # [s] STRING: the window the amplitudes are measured over
    frequency: float | None = None       # [Hz] STRING: the leader's oscillation
    notes: tuple[str, ...] = field(default_factory=tuple)


def _braking(name, test, source, speed, decel, at, end, criterion, gap=None, vehicles=PLATOON_SIZE, notes=()):
    return BatteryCase(name, test, source, criterion, NO_COLLISION, speed, speed, end, vehicles,
                       script={"segments": [{"at": at, "accel": -decel}]}, gap=gap, notes=tuple(notes))


_NO_CONTACT = "no collision; margin: the smallest bumper gap of a tested vehicle [m]"


def _cases() -> tuple[BatteryCase, ...]:
    out = [_braking("plexe_braking", "braking leader", "Plexe's braking example (Segata et al. 2014): a platoon "
                    "at 100 km/h whose leader brakes at 8 m/s^2", kmh(100), 8.0, 5.0, 20.0, _NO_CONTACT)]
    for gap in (12.0, 40.0):
        for decel in (2.0, 6.0):
            out.append(_braking(f"ccrb_{gap:.0f}m_{decel:.0f}", "Euro NCAP CCRb",
                                f"Euro NCAP AEB Car-to-Car Rear braking: both at 50 km/h, {gap:.0f} m apart, the "
                                f"target brakes at {decel:.0f} m/s^2 to a stop", kmh(50), decel, 2.0, 20.0,
                                _NO_CONTACT, gap=gap, vehicles=2))
    amplitude, frequency, start, cycles = kmh(10), 0.2, 5.0, 8
    out.append(BatteryCase(
        "plexe_sinusoid", "sinusoidal leader", "Plexe's sinusoidal example: the leader's speed 100 km/h +/- 10 km/h "
        "at 0.2 Hz", "no collision, and the oscillation does not grow down the platoon: every member's speed "
        "amplitude at most its predecessor's (1 + 0.01); margin: 1.01 - the largest ratio", STRING, kmh(100),
        kmh(110), start + cycles / frequency, script={"sine_amplitude": amplitude, "sine_frequency": frequency,
                                                      "sine_start": start, "sine_cycles": float(cycles)},
        window=(start + 2 / frequency, start + cycles / frequency), frequency=frequency,
        notes=("the road's limit is the oscillation's top, 110 km/h, so that no controller is held below what it "
               "follows",)))
    stop_go = [{"at": 5.0, "accel": -2.0}, {"at": 12.0, "accel": 0.0}, {"at": 17.0, "accel": 1.5},
               {"at": 17.0 + kmh(50) / 1.5, "accel": 0.0}]
    repeat = [{"at": s["at"] + 26.0, "accel": s["accel"]} for s in stop_go]
    out.append(BatteryCase(
        "stop_and_go", "stop-and-go", "after ISO 22179 (full speed range ACC): the leader stops from 50 km/h at "
        "2 m/s^2, stands 5 s, starts at 1.5 m/s^2, twice (figures ours)", _NO_CONTACT, NO_COLLISION, kmh(50),
        kmh(50), 60.0, script={"segments": stop_go + repeat}))
    out.append(_braking("emergency_stop", "emergency stop", "a leader's emergency stop from 120 km/h at 9 m/s^2 "
                        "(SUMO's emergencyDecel of a passenger car, RSS's brake_max here)", kmh(120), 9.0, 5.0,
                        20.0, _NO_CONTACT))
    ego, slower = kmh(60), kmh(20)   # UN R157: the ALKS at 60 km/h, the cutter 20 km/h (5.55 m/s) slower
    for gap, lateral in ((30.0, 2.0), (10.0, 3.0)):
        out.append(BatteryCase(
            f"r157_cut_in_{gap:.0f}m", "UN R157 cut-in",
            f"UN R157 (ALKS) cut-in: ego at 60 km/h, the cutter 20 km/h slower starts its lane change {gap:.0f} m "
            f"ahead at {lateral:.0f} m/s lateral speed", "no worse than the regulation's reference driver from the "
            "moment the cutter is on the ego's lane (it brakes at 6 m/s^2 after 0.25 s: EU 2022/1426's TTC table, "
            "0.71 s at 20 km/h): no collision where it has none, else an impact no faster than its; margin: the "
            "smallest bumper gap [m], or minus the impact speed beyond the reference's", CUT_IN, ego, ego, 20.0,
            vehicles=1, radar=True,
            scripted=({"id": "cutter", "ahead": gap + 30.0, "lane": 1, "speed": ego - slower, "change_lane": 0,
                       "gap_to": "leader", "change_gap": gap, "lateral_speed": lateral},)))
    out.append(BatteryCase(
        "cut_out_stopped", "cut-out", "after Euro NCAP's Assisted Driving protocol (2020): the car ahead changes "
        "lanes and reveals a stopped car (80 km/h, 40 m before it, 2 m/s lateral: figures ours)", _NO_CONTACT,
        NO_COLLISION, kmh(80), kmh(80), 20.0, vehicles=1, radar=True,
        scripted=({"id": "lead", "ahead": "headway", "lane": 0, "speed": kmh(80), "change_lane": 1,
                   "gap_to": "stopped", "change_gap": 40.0, "lateral_speed": 2.0},
                  {"id": "stopped", "ahead": 300.0, "lane": 0, "speed": 0.0})))
    return tuple(out)


#: Every case of the battery, in the order of its table.
CASES: tuple[BatteryCase, ...] = _cases()
#: The tests, in order, each with its cases.
TESTS: dict[str, list[BatteryCase]] = {}
for _case in CASES:
    TESTS.setdefault(_case.test, []).append(_case)


def road_name(limit: float) -> str:
    """The file stem of the road at a speed limit [m/s]."""
    return f"road_{limit:.2f}".replace(".", "_")


def road_files(limit: float) -> dict[str, str]:
    """The plain nodes and edges of the battery's road at a speed limit [m/s] (file name -> XML text)."""
    nodes = ('<nodes>\n    <node id="start" x="0.0" y="0.0"/>\n'
             f'    <node id="end" x="{ROAD_LENGTH_M!r}" y="0.0"/>\n</nodes>\n')
    edges = (f'<edges>\n    <edge id="road" from="start" to="end" numLanes="2" speed="{limit!r}"/>\n</edges>\n')
    return {"road.nod.xml": nodes, f"{road_name(limit)}.edg.xml": edges}


def case_scenario(case: BatteryCase, time_headway: float, spacing_offset: float = 0.0,
                  network_dir: str = "networks") -> dict:
    """The case's scenario (the file's shape) for a controller keeping ``time_headway`` [s] and
    ``spacing_offset`` [m] on top of T v front to front (the standstill policy's L + s0; 0: the paper's); its
    network ``<network_dir>/<road_name>.net.xml`` (netconvert's of :func:`road_files`) relative to the scenario
    file.  The controller's own tables go on top of it."""
    v, T, L = case.speed, float(time_headway), VEHICLE_LENGTH_M
    spacing = float(spacing_offset) + T * v   # front to front, as the run places the platoon
    platoon = {"vehicles": case.vehicles, "time_headway": T, "speed": v, "leader_position": LEADER_START_M,
               "vehicle_length": L}
    if case.gap is not None and case.vehicles > 1:   # the first follower starts at the source's bumper gap
        platoon["perturbations"] = [{"vehicle": 2, "dx": spacing - L - case.gap}]
    raw = {"simulation": {"step_length": STEP_S, "end": case.end},
           "network": {"net": f"{network_dir}/{road_name(case.limit)}.net.xml"},
           "route": {"edges": ["road"]}, "platoon": platoon, "detectors": {"enabled": False}}
    if case.script is not None:
        raw["script"] = dict(case.script)
    scripted = []
    for s in case.scripted:
        entry = {k: w for k, w in s.items() if k != "ahead"}
        ahead = spacing if s["ahead"] == "headway" else s["ahead"]   # front to front, from the leader's start
        entry["position"] = LEADER_START_M + ahead
        if entry.get("gap_to") == "leader":
            entry["gap_to"] = "platoon.1"
        scripted.append(entry)
    if scripted:
        raw["scripted"] = scripted
    return raw
