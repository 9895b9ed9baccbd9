<!-- Three lanes at 120 km/h in three 1.5-2 km sections, each with its own speed signs. -->
<edges>
  <edge id="s1" from="m0" to="m1" numLanes="3" speed="33.33"/>
  <edge id="s2" from="m1" to="m2" numLanes="3" speed="33.33"/>
  <edge id="s3" from="m2" to="m3" numLanes="3" speed="33.33"/>
</edges>
