<!-- The square arena: floor and four walls whose inner faces lie at x, y = +-2.0 m (the
     half-size is a config field, arena.half_size; robot/world.py resizes the walls and adds
     obstacles, sources and the robot with dm_control.mjcf). -->
<mujoco model="arena">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>
  <include file="common/materials.xml"/>
  <visual>
    <global offwidth="640" offheight="640"/>
  </visual>
  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor" contype="0" conaffinity="0"/>
    <geom name="wall_n" type="box" pos="0 2.05 0.1" size="2.1 0.05 0.1" material="wall"/>
    <geom name="wall_e" type="box" pos="2.05 0 0.1" size="0.05 2.1 0.1" material="wall"/>
    <geom name="wall_s" type="box" pos="0 -2.05 0.1" size="2.1 0.05 0.1" material="wall"/>
    <geom name="wall_w" type="box" pos="-2.05 0 0.1" size="0.05 2.1 0.1" material="wall"/>
  </worldbody>
</mujoco>
