<!-- A bent road with a side branch: junctions with internal lanes of non-zero length. -->
<nodes>
  <node id="a" x="0" y="0"/>
  <node id="b" x="700" y="0"/>
  <node id="c" x="1000" y="300"/>
  <node id="d" x="1600" y="300"/>
  <node id="e" x="2400" y="300"/>
  <node id="f" x="1000" y="-300"/>
</nodes>
