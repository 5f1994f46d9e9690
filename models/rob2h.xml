<!-- Rob2 with Rob1's heat sensors (the four-behaviour world, four-tinbergen): ultrasonic, infrared, touch, light and heat sensors, plus food and predator sensors, on each side.
     The robot is a 0.2 m square that never turns and moves in 8 absolute directions (two
     velocity-servoed slide joints). The modalities computed from geometry (light, heat, food,
     predator) are declared in the custom text "modalities"; robot/sim.py reads it. -->
<mujoco model="rob2h">
  <compiler angle="radian"/>
  <include file="common/materials.xml"/>
  <custom>
    <text name="modalities" data="us ir touch light heat food predator"/>
  </custom>
  <include file="common/chassis.xml"/>
  <actuator>
    <velocity name="drive_x" joint="slide_x" kv="200" ctrlrange="-1 1" ctrllimited="true"/>
    <velocity name="drive_y" joint="slide_y" kv="200" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
  <include file="common/sensors.xml"/>
</mujoco>
