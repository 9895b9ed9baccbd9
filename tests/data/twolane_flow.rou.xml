<!-- Background traffic on the two-lane short road: SUMO's own Krauss drivers. -->
<routes>
  <vType id="car" length="4.5" maxSpeed="30" sigma="0.5"/>
  <route id="through" edges="up zone down"/>
  <flow id="bg" type="car" route="through" begin="0" end="60" vehsPerHour="900" departLane="best" departSpeed="max"/>
</routes>
