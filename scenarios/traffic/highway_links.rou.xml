<routes>
    <!-- Background traffic on the interchange links of SUMO's highway game network:
         cars joining from link 153189987's other arm (153190012) at the first junction,
         where the platoon's route enters on the left lane; they keep right, may change
         lanes towards the platoon, and leave by 153190030. -->
    <vType id="link_car" length="4.5" minGap="2.5" accel="2.6" decel="4.5" sigma="0.5"/>
    <route id="links_in" edges="153190012 153189987 201967353 201285011 153189984 153189955 153180756 153180757 201963249 153180754 201285010 153190030"/>
    <flow id="links" type="link_car" route="links_in" begin="0" end="3600" vehsPerHour="900" departSpeed="max" departLane="best"/>
</routes>
