<!-- A stream of cars onto the work-zone road of scenarios/workzone.toml: 1800 veh/h on its one lane, arriving at
     random (exponential gaps between departures), for 10 minutes. -->
<routes>
    <vType id="car" length="5" minGap="2.5" accel="2.6" decel="4.5" sigma="0.5" speedFactor="1" speedDev="0"/>
    <route id="through" edges="upstream zone downstream"/>
    <flow id="stream" type="car" route="through" begin="0" end="600" period="exp(0.5)" departLane="0"
          departSpeed="desired" departPos="base"/>
</routes>
