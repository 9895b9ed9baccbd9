<!-- The short road with two lanes: room for a vehicle beside the platoon to cut in. -->
<edges>
  <edge id="up" from="a" to="b" numLanes="2" speed="20"/>
  <edge id="zone" from="b" to="c" numLanes="2" speed="10"/>
  <edge id="down" from="c" to="d" numLanes="2" speed="20"/>
</edges>
