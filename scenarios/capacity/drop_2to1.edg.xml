<!-- 2 lanes at 33.33 m/s; the work zone's signs at the taper (22.22 m/s), whose 1 rightmost lane(s) end at its end; 1 lane(s) through the zone; 2 after it. -->
<edges>
  <edge id="approach" from="n0" to="n1" numLanes="2" speed="33.33"/>
  <edge id="taper" from="n1" to="n2" numLanes="2" speed="22.22"/>
  <edge id="zone" from="n2" to="n3" numLanes="1" speed="22.22"/>
  <edge id="exit" from="n3" to="n4" numLanes="2" speed="33.33"/>
</edges>
