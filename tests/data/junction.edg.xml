<!-- 2 lanes at 25 m/s, 2 lanes with different limits (lane 0: 20, lane 1: 30),
     1 lane at 15 m/s, 1 lane at 20 m/s; "side" branches off at b. -->
<edges>
  <edge id="e1" from="a" to="b" numLanes="2" speed="25"/>
  <edge id="e2" from="b" to="c" numLanes="2" speed="20">
    <lane index="1" speed="30"/>
  </edge>
  <edge id="e3" from="c" to="d" numLanes="1" speed="15"/>
  <edge id="e4" from="d" to="e" numLanes="1" speed="20"/>
  <edge id="side" from="b" to="f" numLanes="1" speed="20"/>
</edges>
