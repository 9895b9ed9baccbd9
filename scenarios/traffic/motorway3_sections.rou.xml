<!-- Background cars on the sectioned three-lane motorway (SUMO's Krauss drivers). -->
<routes>
  <vType id="car" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1"/>
  <route id="through" edges="s1 s2 s3"/>
  <flow id="ahead" type="car" route="through" begin="0" end="1" number="10" departLane="random" departPos="random_free" departSpeed="desired"/>
  <flow id="cars" type="car" route="through" begin="0" end="200" vehsPerHour="1500" departLane="best" departSpeed="desired"/>
</routes>
