<!-- A work zone announced during the run: from t = 20 s a rerouter closes the right lane of
     section s2 to cars and trucks (SUMO's closingLaneReroute changes the lane's permissions;
     its connections stay in the network). -->
<additional>
  <rerouter id="close_s2_right" edges="s1">
    <interval begin="20" end="100000">
      <closingLaneReroute id="s2_0" disallow="passenger truck"/>
    </interval>
  </rerouter>
</additional>
