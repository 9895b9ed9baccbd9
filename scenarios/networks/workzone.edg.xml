<!-- The paper's work zone on one lane: 20 m/s, a 10 m/s zone of 2.5 km, 20 m/s after it. -->
<edges>
  <edge id="upstream" from="n0" to="n1" numLanes="1" speed="20"/>
  <edge id="zone" from="n1" to="n2" numLanes="1" speed="10"/>
  <edge id="downstream" from="n2" to="n3" numLanes="1" speed="20"/>
</edges>
