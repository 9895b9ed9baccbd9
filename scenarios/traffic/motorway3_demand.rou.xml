<!-- Ten minutes of motorway demand on the three-lane road of motorway_closure.toml: cars and trucks of SUMO's
     Krauss drivers, arriving at random (exponential gaps between departures). -->
<routes>
  <vType id="car" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1"/>
  <vType id="truck" vClass="truck" length="12" maxSpeed="25" sigma="0.5" speedDev="0.05"/>
  <route id="through" edges="approach zone exit"/>
  <flow id="cars" type="car" route="through" begin="0" end="600" period="exp(0.8)" departLane="best"
        departSpeed="desired"/>
  <flow id="trucks" type="truck" route="through" begin="0" end="600" period="exp(0.1)" departLane="0"
        departSpeed="desired"/>
</routes>
