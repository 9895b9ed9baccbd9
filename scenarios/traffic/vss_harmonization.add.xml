<!-- Speed harmonization ahead of a (notional) queue downstream: the signs over sections
     s2 and s3 step the limit down to 100, then 80 km/h, and release it again. -->
<additional>
  <variableSpeedSign id="vss_s2" lanes="s2_0 s2_1 s2_2">
    <step time="20" speed="27.78"/>
    <step time="50" speed="22.22"/>
    <step time="120" speed="33.33"/>
  </variableSpeedSign>
  <variableSpeedSign id="vss_s3" lanes="s3_0 s3_1 s3_2">
    <step time="40" speed="22.22"/>
    <step time="130" speed="33.33"/>
  </variableSpeedSign>
</additional>
