<routes>
    <!-- Background traffic on the interchange links of SUMO's highway game network, all joining
         from link 153190012 at junction 1285390101, where the platoon's route enters on the
         left lane: 900 veh/h keep right and leave by 153190030; 600 veh/h head for the left
         fork 153190025, the platoon's exit, so they change into the platoon's lane on the next
         120 m of two-lane links, in front of or between its members. -->
    <vType id="link_car" length="4.5" minGap="2.5" accel="2.6" decel="4.5" sigma="0.5"/>
    <route id="links_right" edges="153190012 153189987 201967353 201285011 153189984 153189955 153180756 153180757 201963249 153180754 201285010 153190030"/>
    <route id="links_left" edges="153190012 153189987 201967353 201285011 153189984 153190025"/>
    <flow id="right" type="link_car" route="links_right" begin="0" end="3600" vehsPerHour="900" departSpeed="max"/>
    <flow id="left" type="link_car" route="links_left" begin="0" end="3600" vehsPerHour="600" departSpeed="max"/>
</routes>
