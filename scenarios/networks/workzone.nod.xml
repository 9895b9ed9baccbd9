<!-- A straight single-lane road, 7.5 km: x in metres. -->
<nodes>
  <node id="n0" x="0" y="0"/>
  <node id="n1" x="3000" y="0"/>
  <node id="n2" x="5500" y="0"/>
  <node id="n3" x="7500" y="0"/>
</nodes>
