<routes>
    <!-- Traffic on SUMO's highway game network, lighter than the game's own 7500 veh/h: 1800 veh/h
         on the three-lane main line, most of it keeping right, i.e. on the lane the platoon merges
         into; and 360 veh/h of ramp drivers on the platoon's own route (from the game's file). -->
    <vType id="main_car" length="5.0" minGap="2.5" sigma="0.5" speedFactor="normc(1,0.1,0.7,1.3)"/>
    <vType id="ramp_car" length="5.0" minGap="2.5" sigma="0.5" lcCooperativeSpeed="0.9" lcKeepRight="1" lcAssertive="1.2"/>
    <route id="main" edges="145354574 189597495 E0 191842213 153177809 153177820"/>
    <route id="ramp" edges="153180751 201283198 201283198.145 201283198.145.16 E0 191842213 153177809 153177820"/>
    <flow id="main" type="main_car" route="main" begin="0" end="3600" vehsPerHour="1800" departSpeed="max" departLane="best"/>
    <flow id="ramp" type="ramp_car" route="ramp" begin="0" end="3600" vehsPerHour="360" departSpeed="19.44"/>
</routes>
