<!-- A column of cars on the middle lane (1) of the closure motorway, 45 m apart (a 40.5 m gap) from
     x = 650 m to 1250 m, alongside and behind a platoon on the right lane that must move there
     before the closure at 2000 m: the platoon does not fit in until the column has passed.
     The cars keep their lane (no lane-change wishes) and drive the limit exactly. -->
<routes>
  <vType id="column" length="4.5" minGap="2.5" sigma="0" speedFactor="1" lcStrategic="-1" lcSpeedGain="0" lcKeepRight="0" lcCooperative="0"/>
  <route id="through" edges="approach zone exit"/>
  <vehicle id="col0" type="column" route="through" depart="0" departLane="1" departPos="1250" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col1" type="column" route="through" depart="0" departLane="1" departPos="1205" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col2" type="column" route="through" depart="0" departLane="1" departPos="1160" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col3" type="column" route="through" depart="0" departLane="1" departPos="1115" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col4" type="column" route="through" depart="0" departLane="1" departPos="1070" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col5" type="column" route="through" depart="0" departLane="1" departPos="1025" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col6" type="column" route="through" depart="0" departLane="1" departPos="980" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col7" type="column" route="through" depart="0" departLane="1" departPos="935" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col8" type="column" route="through" depart="0" departLane="1" departPos="890" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col9" type="column" route="through" depart="0" departLane="1" departPos="845" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col10" type="column" route="through" depart="0" departLane="1" departPos="800" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col11" type="column" route="through" depart="0" departLane="1" departPos="755" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col12" type="column" route="through" depart="0" departLane="1" departPos="710" departSpeed="max" insertionChecks="none"/>
  <vehicle id="col13" type="column" route="through" depart="0" departLane="1" departPos="665" departSpeed="max" insertionChecks="none"/>
</routes>
