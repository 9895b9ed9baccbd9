<!-- A faster work zone on the nodes of workzone.nod.xml: 30 m/s, a 15 m/s zone of 2.5 km, 30 m/s after it. -->
<edges>
  <edge id="upstream" from="n0" to="n1" numLanes="1" speed="30"/>
  <edge id="zone" from="n1" to="n2" numLanes="1" speed="15"/>
  <edge id="downstream" from="n2" to="n3" numLanes="1" speed="30"/>
</edges>
