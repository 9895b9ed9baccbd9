<additional>
    <!-- The ramp meter J2 of SUMO's highway game (red for 10000 s until the player acts)
         switched to a program of its own that stays green: SUMO runs the program loaded last. -->
    <tlLogic id="J2" type="static" programID="platoon_green" offset="0">
        <phase duration="100000" state="GG"/>
    </tlLogic>
</additional>
