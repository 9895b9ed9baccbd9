<!-- A variable speed sign on the short road's first edge: 20 -> 15 m/s at t = 5 s. -->
<additional>
  <variableSpeedSign id="vss_up" lanes="up_0">
    <step time="5" speed="15"/>
  </variableSpeedSign>
</additional>
