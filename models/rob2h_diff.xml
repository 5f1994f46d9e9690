<!-- Rob2 with Rob1's heat sensors (rob2h) on a differential-drive body (robot.body=diff): ultrasonic, infrared, touch, light and heat sensors, plus food and predator sensors, on each side.
     The same 0.2 m square chassis and sensor sites as rob2.xml on a free joint, two driven wheels
     (velocity servos on hinge joints, wheel angular velocity in rad/s) and two casters
     (common/chassis_diff.xml); a "compass" framequat sensor gives the chassis orientation.
     robot/sim.py's motor layer turns the 8 absolute directions into wheel speeds. -->
<mujoco model="rob2h">
  <compiler angle="radian"/>
  <include file="common/materials.xml"/>
  <custom>
    <text name="modalities" data="us ir touch light heat food predator"/>
  </custom>
  <include file="common/chassis_diff.xml"/>
  <actuator>
    <velocity name="wheel_left" joint="wheel_left" kv="0.3" ctrlrange="-40 40" ctrllimited="true"
              forcerange="-0.3 0.3" forcelimited="true"/>
    <velocity name="wheel_right" joint="wheel_right" kv="0.3" ctrlrange="-40 40" ctrllimited="true"
              forcerange="-0.3 0.3" forcelimited="true"/>
  </actuator>
  <include file="common/sensors.xml"/>
  <sensor>
    <framequat name="compass" objtype="xbody" objname="chassis"/>
  </sensor>
</mujoco>
