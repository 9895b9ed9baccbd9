<!-- A lane drop 2 -> 1 lanes along the x axis, x in metres (sumo-platoon init with a lane drop). -->
<nodes>
  <node id="n0" x="0.0" y="0"/>
  <node id="n1" x="2000.0" y="0"/>
  <node id="n2" x="2250.0" y="0"/>
  <node id="n3" x="3250.0" y="0"/>
  <node id="n4" x="4250.0" y="0"/>
</nodes>
