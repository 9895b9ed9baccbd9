<!-- The demand of scenarios/motorway_mixed.toml (scenarios/traffic/motorway3_demand.rou.xml) for SUMO's simpla:
     30 % of the cars are connected (vType car_connected, drawn by SUMO from the distribution "car"), and simpla
     switches them to CACC vTypes with tau 1 s as they form platoons (simpla.cfg.xml). tools/bench's simpla part. -->
<routes>
  <vTypeDistribution id="car">
    <vType id="car_human" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1" probability="0.7"/>
    <vType id="car_connected" length="4.5" maxSpeed="40" sigma="0.5" speedDev="0.1" probability="0.3"/>
  </vTypeDistribution>
  <vType id="cacc_leader" length="4.5" maxSpeed="40" speedDev="0.1" carFollowModel="CACC" tau="1.0"/>
  <vType id="cacc_follower" length="4.5" maxSpeed="40" speedDev="0.1" carFollowModel="CACC" tau="1.0"/>
  <vType id="cacc_catchup" length="4.5" maxSpeed="40" speedDev="0.1" carFollowModel="CACC" tau="1.0"/>
  <vType id="cacc_catchup_follower" length="4.5" maxSpeed="40" speedDev="0.1" carFollowModel="CACC" tau="1.0"/>
  <vType id="truck" vClass="truck" length="12" maxSpeed="25" sigma="0.5" speedDev="0.05"/>
  <route id="through" edges="approach zone exit"/>
  <flow id="cars" type="car" route="through" begin="0" end="600" period="exp(0.8)" departLane="best"
        departSpeed="desired"/>
  <flow id="trucks" type="truck" route="through" begin="0" end="600" period="exp(0.1)" departLane="0"
        departSpeed="desired"/>
</routes>
