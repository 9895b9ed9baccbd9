<!-- SUMO's simpla on scenarios/motorway_mixed.toml's demand (motorway_mixed.rou.xml): the connected cars form
     platoons of at most 10, switching to CACC vTypes with tau 1 s; simpla decides once a second (its default
     control rate; tools/bench also runs it at 0.1 s). Every other setting is simpla's template's. -->
<configuration>
    <controlRate value="1.0"/>
    <vehicleSelectors value="car_connected"/>
    <maxVehicles value="10"/>
    <maxPlatoonGap value="15.0"/>
    <catchupDist value="50.0"/>
    <maxPlatoonHeadway value="1.5"/>
    <catchupHeadway value="6.0"/>
    <switchImpatienceFactor value="0.1"/>
    <platoonSplitTime value="3.0"/>
    <edgeLookAhead value="3"/>
    <distLookAhead value="500.0"/>
    <useHeadway value="true"/>
    <lcMinDist value="100.0"/>
    <lcMode original="597" leader="597" follower="514" catchup="514" catchupFollower="514"/>
    <speedFactor original="1.0" leader="1.0" follower="1.1" catchup="1.2" catchupFollower="1.3"/>
    <verbosity value="0"/>
    <vTypeMap original="car_connected" leader="cacc_leader" follower="cacc_follower" catchup="cacc_catchup"
              catchupFollower="cacc_catchup_follower"/>
</configuration>
