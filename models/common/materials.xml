<!-- Shared materials and visual defaults for every animat model. -->
<mujoco>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".55 .55 .55" rgb2=".45 .45 .45" width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0"/>
    <material name="wall" rgba=".35 .35 .4 1"/>
    <material name="obstacle" rgba=".5 .35 .25 1"/>
    <material name="chassis" rgba=".2 .45 .85 1"/>
    <material name="sensor" rgba=".9 .9 .2 1"/>
  </asset>
</mujoco>
