<!-- Background traffic on the three-lane motorway: SUMO's Krauss drivers and trucks,
     some already on the road around the platoon at t = 0, then steady flows. -->
<routes>
  <vType id="car" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1"/>
  <vType id="truck" vClass="truck" length="12" maxSpeed="25" sigma="0.5" speedDev="0.05"/>
  <route id="through" edges="approach zone exit"/>
  <flow id="ahead1" type="car" route="through" begin="0" end="1" number="4" departLane="1" departPos="random_free" departSpeed="desired"/>
  <flow id="ahead2" type="car" route="through" begin="0" end="1" number="4" departLane="2" departPos="random_free" departSpeed="desired"/>
  <flow id="cars" type="car" route="through" begin="0" end="200" vehsPerHour="1200" departLane="best" departSpeed="desired"/>
  <flow id="trucks" type="truck" route="through" begin="0" end="200" vehsPerHour="200" departLane="0" departSpeed="desired"/>
</routes>
