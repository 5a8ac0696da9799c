<?xml version="1.0" encoding="utf-8"?>
<commonRoad timeStepSize="0.1" commonRoadVersion="2020a" benchmarkID="ZAM_BadRecords-1_1_T-1">
  <lanelet id="1">
    <leftBound><point><x>0</x><y>1.75</y></point><point><x>50</x><y>1.75</y></point></leftBound>
    <rightBound><point><x>0</x><y>-1.75</y></point><point><x>50</x><y>-1.75</y></point></rightBound>
    <successor ref="99"/>
    <adjacentLeft ref="2" drivingDir="opposite"/>
    <laneletType>urban</laneletType>
    <trafficLightRef ref="7"/>
    <trafficLightRef ref="8"/>
  </lanelet>
  <lanelet id="2">
    <leftBound><point><x>50</x><y>5.25</y></point><point><x>0</x><y>5.25</y></point></leftBound>
    <rightBound><point><x>50</x><y>1.75</y></point><point><x>0</x><y>1.75</y></point></rightBound>
  </lanelet>
  <lanelet id="3">
    <leftBound><point><x>NaN</x><y>1.75</y></point><point><x>50</x><y>1.75</y></point></leftBound>
    <rightBound><point><x>0</x><y>-1.75</y></point><point><x>50</x><y>-1.75</y></point></rightBound>
  </lanelet>
  <lanelet id="4">
    <leftBound><point><x>0</x><y>1.75</y></point><point><x>50</x><y>1.75</y></point></leftBound>
  </lanelet>
  <lanelet id="five"/>
  <trafficLight id="7">
    <cycle><cycleElement><duration>10</duration><color>red</color></cycleElement><cycleElement><duration>10</duration><color>green</color></cycleElement></cycle>
  </trafficLight>
  <trafficLight id="9">
    <cycle><cycleElement><duration>ten</duration><color>red</color></cycleElement></cycle>
  </trafficLight>
  <trafficLight id="10">
    <cycle><cycleElement><duration>10</duration><color>purple</color></cycleElement></cycle>
  </trafficLight>
  <dynamicObstacle id="100">
    <type>car</type>
    <shape><rectangle><length>4.5</length><width>1.8</width></rectangle></shape>
    <initialState>
      <position><point><x>5</x><y>0</y></point></position>
      <orientation><exact>0</exact></orientation><time><exact>0</exact></time><velocity><exact>10</exact></velocity>
    </initialState>
    <trajectory>
      <state><position><point><x>6</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>1</exact></time><velocity><exact>10</exact></velocity></state>
      <state><position><point><x>inf</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>2</exact></time></state>
      <state><position><point><x>8</x><y>0</y></point></position><orientation><exact>0</exact></orientation><time><exact>2.5</exact></time></state>
    </trajectory>
  </dynamicObstacle>
  <dynamicObstacle id="101">
    <type>car</type>
    <shape><rectangle><length>-4</length><width>1.8</width></rectangle></shape>
    <initialState><position><point><x>5</x><y>3</y></point></position><orientation><exact>0</exact></orientation><time><exact>0</exact></time></initialState>
  </dynamicObstacle>
  <dynamicObstacle id="102">
    <type>car</type>
    <shape><rectangle><length>4</length><width>1.8</width></rectangle></shape>
  </dynamicObstacle>
</commonRoad>
