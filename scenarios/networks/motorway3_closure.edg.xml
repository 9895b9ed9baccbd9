<!-- Three lanes at 120 km/h; a 1.5 km work zone at 80 km/h with the right lane (0) closed. -->
<edges>
  <edge id="approach" from="m0" to="m1" numLanes="3" speed="33.33"/>
  <edge id="zone" from="m1" to="m2" numLanes="3" speed="22.22">
    <lane index="0" disallow="all"/>
  </edge>
  <edge id="exit" from="m2" to="m3" numLanes="3" speed="33.33"/>
</edges>
