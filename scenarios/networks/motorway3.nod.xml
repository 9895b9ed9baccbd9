<!-- A straight three-lane motorway, 5 km: x in metres. -->
<nodes>
  <node id="m0" x="0" y="0"/>
  <node id="m1" x="2000" y="0"/>
  <node id="m2" x="3500" y="0"/>
  <node id="m3" x="5000" y="0"/>
</nodes>
