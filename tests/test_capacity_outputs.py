"""Reading SUMO's outputs of a capacity case, on hand-written files in SUMO's formats."""
from __future__ import annotations

import math

import pytest

from sumo_platoon.scenario.study import MeasuresTable
from sumo_platoon.sumo.prepare.capacity import Closure, Mix, piece_rates, vtypes_xml
from sumo_platoon.sumo.readouts.capacity import (case_measures, read_conflicts, read_edge_sums, read_intervals,
                                                read_log_counts, read_trips, safety_measures)
from sumo_platoon.sumo.readouts.detectors import DetectorOutputError

CLOSURE = Closure(("approach", "zone"), "zone", 2, 1, (("closure_0", "zone_0", 100.0),),
                  (("queue_0", ("approach_0",), 0.0, 500.0, 500.0), ("queue_1", ("approach_1",), 0.0, 500.0, 500.0)))


def _e1(counts) -> str:
    rows = "".join(f'  <interval begin="{60 * k}.00" end="{60 * (k + 1)}.00" id="closure_0" nVehContrib="{c}" '
                   f'flow="{60 * c}"/>\n' for k, c in enumerate(counts))
    return f"<detector>\n{rows}</detector>\n"


def _e2(jams) -> str:
    rows = ""
    for k, (j0, j1) in enumerate(jams):
        for det, j in (("queue_0", j0), ("queue_1", j1)):
            rows += (f'  <interval begin="{60 * k}.00" end="{60 * (k + 1)}.00" id="{det}" '
                     f'meanMaxJamLengthInMeters="{j}" maxJamLengthInMeters="{2 * j}"/>\n')
    return f"<detector>\n{rows}</detector>\n"


TRIPS = """<tripinfos>
  <tripinfo id="a" depart="0" departDelay="2" arrival="100" duration="100" timeLoss="10"/>
  <tripinfo id="b" depart="5" departDelay="0" arrival="205" duration="200" timeLoss="30"/>
  <tripinfo id="c" depart="9" departDelay="1" arrival="-1" duration="50" timeLoss="5"/>
</tripinfos>
"""
SSM = """<SSMLog>
  <conflict begin="1" end="9" ego="a" foe="b"><minTTC time="5.00" position="0,0" type="2" value="1.20"/></conflict>
  <conflict begin="1" end="9" ego="b" foe="a"><minTTC time="5.00" position="0,0" type="3" value="1.20"/></conflict>
  <conflict begin="3" end="7" ego="c" foe="a"><minTTC time="4.00" position="0,0" type="2" value="NA"/></conflict>
</SSMLog>
"""
LOG = """Vehicles:
 Inserted: 812 (Loaded: 900)
 Running: 40
 Waiting: 88
 Teleports: 3 (Collisions: 3)
 Emergency Braking: 12
Warning: Teleporting vehicle 'x'; collision with vehicle 'y', lane='zone_0', gap=-0.1, time=3.0, stage=move.
"""


def test_the_readers_take_sumo_s_files_apart(tmp_path):
    (tmp_path / "e1.xml").write_text(_e1([3, 4]))
    got = read_intervals(tmp_path / "e1.xml", ["closure_0"], ("nVehContrib",))["closure_0"]
    assert list(got["begin"]) == [0.0, 60.0] and list(got["nVehContrib"]) == [3.0, 4.0]
    (tmp_path / "tripinfo.xml").write_text(TRIPS)
    t = read_trips(tmp_path / "tripinfo.xml")
    assert list(t["arrived"]) == [True, True, False] and list(t["departDelay"]) == [2.0, 0.0, 1.0]
    (tmp_path / "ssm.xml").write_text(SSM)
    s = read_conflicts(tmp_path / "ssm.xml")
    assert list(s["ego"]) == ["a", "b", "c"] and s["ttc"][0] == 1.2 and math.isnan(s["ttc"][2])
    (tmp_path / "em.xml").write_text('<meandata><interval><edge id="a" fuel_abs="1000" CO2_abs="3000"/>'
                                     '<edge id="b" fuel_abs="500" CO2_abs="1500"/></interval></meandata>')
    assert read_edge_sums(tmp_path / "em.xml", ("fuel_abs", "CO2_abs")) == {"fuel_abs": 1500.0, "CO2_abs": 4500.0}
    (tmp_path / "sumo.log").write_text(LOG)
    # the warning line names a collision too; only SUMO's statistics count
    assert read_log_counts(tmp_path / "sumo.log") == {"inserted": 812, "waiting": 88, "teleports": 3,
                                                      "collisions": 3, "emergency_braking": 12}


def test_a_missing_or_broken_output_names_its_file(tmp_path):
    with pytest.raises(DetectorOutputError, match="e2.xml: SUMO wrote no such output"):
        read_intervals(tmp_path / "e2.xml", ["queue_0"], ("meanMaxJamLengthInMeters",))
    (tmp_path / "e1.xml").write_text("<detector><interval")
    with pytest.raises(DetectorOutputError, match="not readable XML"):
        read_intervals(tmp_path / "e1.xml", ["closure_0"], ("nVehContrib",))


def test_a_case_s_measures_from_its_files(tmp_path):
    # 60-s intervals: 20, 25, 25, 24, 22, 21 vehicles; the queue (lane 1's jam >= 100 m) from interval 3 on
    (tmp_path / "e1.xml").write_text(_e1([20, 25, 25, 24, 22, 21]))
    (tmp_path / "e2.xml").write_text(_e2([(0, 0), (10, 20), (30, 40), (50, 150), (90, 300), (80, 260)]))
    (tmp_path / "tripinfo.xml").write_text(TRIPS)
    (tmp_path / "sumo.log").write_text(LOG)
    m = MeasuresTable(queue_length=100.0, sustain=2, persist=2, ssm=False, emissions=False, safety=False)
    got = case_measures(tmp_path, CLOSURE, m)
    # breakdown at interval 3 (180 s); 2-windows from interval 1 on: (1500 + 1500)/2 = 1500 veh/h/lane
    assert got["breakdown_time_s"] == 180.0 and got["breakdown_vphpl"] == pytest.approx(1500.0)
    # discharge over intervals 3, 4, 5: (1440 + 1320 + 1260)/3 = 1340 veh/h/lane
    assert got["discharge_vphpl"] == pytest.approx(1340.0) and got["discharge_intervals"] == 3
    # the largest queue: 2 x 300 m; travel time (100 + 2 + 200 + 0)/2 = 151 s; delay (10 + 2 + 30)/2 = 21 s
    assert got["max_queue_m"] == 600.0 and (got["travel_time_s"], got["delay_s"]) == (151.0, 21.0)
    assert got["collisions"] == 3 and "min_ttc_s" not in got


FCD = """<fcd-export>
  <timestep time="0.00">
    <vehicle id="a" speed="20.00" leaderGap="10.00" leaderSpeed="20.00"/>
    <vehicle id="b" speed="10.00" leaderGap="-1" leaderSpeed="-1"/>
  </timestep>
  <timestep time="1.00">
    <vehicle id="a" speed="22.00" leaderGap="8.00" leaderSpeed="20.00"/>
    <vehicle id="b" speed="10.00" leaderGap="30.00" leaderSpeed="5.00"/>
  </timestep>
</fcd-export>
"""


def test_a_sumo_case_s_safety_measures_from_its_fcd_output(tmp_path):
    import gzip

    with gzip.open(tmp_path / "fcd.xml.gz", "wt") as f:
        f.write(FCD)
    got = safety_measures(tmp_path, "sumo", MeasuresTable(safety_period=1.0))
    # 4 vehicle-samples; time gaps 0.5, nothing, 8/22 = 0.36, 3: below 0.8 s twice, below 0.5 s once
    assert got["share_time_gap_below_0_8"] == 0.5 and got["share_time_gap_below_0_5"] == 0.25
    # closing twice: a at 1 s (TTC 8/2 = 4 s, DRAC 4/16), b at 1 s (TTC 30/5 = 6 s, DRAC 25/60); none below 1.5 s
    assert got["share_ttc_below"] == 0.0 and got["drac_max_mps2"] == pytest.approx(25 / 60)
    assert got["ttc_p1_s"] == pytest.approx(4.0, rel=0.025)
    # RSS ([safety] defaults rho 0.1, 2.6, 4.5, 9): d(20, 20) = 2 + 0.013 + 20.26^2/9 - 400/18 = 25.40 m > 10;
    # d(22, 20) = 2.2 + 0.013 + 22.26^2/9 - 400/18 = 35.05 m > 8; d(10, 5) = 11.32 m < 30: violated 2 of 4
    assert got["share_rss_violation"] == 0.5
    assert got["rss_margin_min_m"] == pytest.approx(8 - (2.2 + 0.013 + 22.26 ** 2 / 9 - 400 / 18))


def test_the_demand_is_a_flow_per_piece_and_the_mixture_a_distribution():
    from sumo_platoon.scenario.study import DemandTable

    d = DemandTable(times=(0.0, 120.0), flows=(600.0, 1800.0), piece=60.0)
    # the profile's mean over each minute: 600 -> 1200 is 900 veh/h, 1200 -> 1800 is 1500 veh/h
    assert [(b, e, round(q, 6)) for b, e, q in piece_rates(d)] == [(0.0, 60.0, 900.0), (60.0, 120.0, 1500.0)]
    lines, type_id = vtypes_xml(Mix({"tau": 1.3}, "cacc", {"carFollowModel": "CACC"}, 0.3))
    assert type_id == "mix" and 'probability="0.7"' in lines[1] and 'probability="0.3"' in lines[2]
    assert vtypes_xml(Mix({"tau": 1.3}, "cacc", {"carFollowModel": "CACC"}, 0.0))[1] == "human"
    assert vtypes_xml(Mix({}, "pkg.mod:law", {}, 1.0))[1] == "pkg.mod-law"
