<edges>
  <edge id="up" from="a" to="b" numLanes="1" speed="20"/>
  <edge id="zone" from="b" to="c" numLanes="1" speed="10"/>
  <edge id="down" from="c" to="d" numLanes="1" speed="20"/>
</edges>
