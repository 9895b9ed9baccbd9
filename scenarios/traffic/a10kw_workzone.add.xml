<!-- A work zone imposed on SUMO's A10KW motorway (tools/game/A10KW in the eclipse-sumo wheel):
     the 1039 m section 264308373 behind the interchange is signed 60 km/h from the start, and its
     right lane is closed to cars and trucks by a rerouter's closingLaneReroute, so SUMO's own
     drivers leave it (into the platoon's middle lane) before the zone. -->
<additional>
  <variableSpeedSign id="zone_60" lanes="264308373_0 264308373_1 264308373_2">
    <step time="0" speed="16.67"/>
  </variableSpeedSign>
  <rerouter id="zone_right_lane" edges="151495040 264308374 399250313">
    <interval begin="0" end="100000">
      <closingLaneReroute id="264308373_0" disallow="passenger truck"/>
    </interval>
  </rerouter>
</additional>
