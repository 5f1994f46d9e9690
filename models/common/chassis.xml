<!-- The square chassis shared by Rob1 and Rob2 (0.2 m side). It never turns: two slide
     joints (x east, y north) driven by velocity servos. On each of the four faces (n, e, s, w):
     a cone of 3 ultrasonic rangefinder sites (-20, 0, +20 degrees off the face normal), one
     infrared rangefinder site, a frictionless bumper pad (condim 1: the robot slides along walls) and a touch-sensor site covering it, and a light/heat
     sensor mount (the light and heat sensors are computed from geometry in robot/sensors.py:
     MuJoCo has no light or heat sensor). -->
<mujoco>
  <worldbody>
    <body name="chassis" pos="0 0 0.08">
      <joint name="slide_x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="slide_y" type="slide" axis="0 1 0" damping="0"/>
      <geom name="chassis_box" type="box" size="0.1 0.1 0.05" mass="2" material="chassis"
            contype="1" conaffinity="1" condim="1" priority="1"/>
      <!-- Bumper pads 2 mm proud of each face and 1 cm short of its corners: the robot
           touches through them, so a contact always lies inside one face's touch site and
           never at a corner shared by two faces. -->
      <geom name="pad_n" type="box" pos="0 0.101 0" size="0.09 0.001 0.045" mass="0.01" material="chassis" condim="1" priority="1"/>
      <geom name="pad_e" type="box" pos="0.101 0 0" size="0.001 0.09 0.045" mass="0.01" material="chassis" condim="1" priority="1"/>
      <geom name="pad_s" type="box" pos="0 -0.101 0" size="0.09 0.001 0.045" mass="0.01" material="chassis" condim="1" priority="1"/>
      <geom name="pad_w" type="box" pos="-0.101 0 0" size="0.001 0.09 0.045" mass="0.01" material="chassis" condim="1" priority="1"/>
      <site name="centre" pos="0 0 0.06" size="0.01"/>
      <!-- north face: normal +y -->
      <site name="us_n_0" pos="0 0.1 0" zaxis="-0.342 0.940 0" size="0.005"/>
      <site name="us_n_1" pos="0 0.1 0" zaxis="0 1 0" size="0.005"/>
      <site name="us_n_2" pos="0 0.1 0" zaxis="0.342 0.940 0" size="0.005"/>
      <site name="ir_n" pos="0.05 0.1 0" zaxis="0 1 0" size="0.005"/>
      <site name="touch_n" type="box" pos="0 0.1 0" size="0.093 0.012 0.05" rgba="0 0 0 0"/>
      <site name="photo_n" pos="-0.05 0.1 0.03" size="0.008" material="sensor"/>
      <!-- east face: normal +x -->
      <site name="us_e_0" pos="0.1 0 0" zaxis="0.940 0.342 0" size="0.005"/>
      <site name="us_e_1" pos="0.1 0 0" zaxis="1 0 0" size="0.005"/>
      <site name="us_e_2" pos="0.1 0 0" zaxis="0.940 -0.342 0" size="0.005"/>
      <site name="ir_e" pos="0.1 -0.05 0" zaxis="1 0 0" size="0.005"/>
      <site name="touch_e" type="box" pos="0.1 0 0" size="0.012 0.093 0.05" rgba="0 0 0 0"/>
      <site name="photo_e" pos="0.1 0.05 0.03" size="0.008" material="sensor"/>
      <!-- south face: normal -y -->
      <site name="us_s_0" pos="0 -0.1 0" zaxis="0.342 -0.940 0" size="0.005"/>
      <site name="us_s_1" pos="0 -0.1 0" zaxis="0 -1 0" size="0.005"/>
      <site name="us_s_2" pos="0 -0.1 0" zaxis="-0.342 -0.940 0" size="0.005"/>
      <site name="ir_s" pos="-0.05 -0.1 0" zaxis="0 -1 0" size="0.005"/>
      <site name="touch_s" type="box" pos="0 -0.1 0" size="0.093 0.012 0.05" rgba="0 0 0 0"/>
      <site name="photo_s" pos="0.05 -0.1 0.03" size="0.008" material="sensor"/>
      <!-- west face: normal -x -->
      <site name="us_w_0" pos="-0.1 0 0" zaxis="-0.940 -0.342 0" size="0.005"/>
      <site name="us_w_1" pos="-0.1 0 0" zaxis="-1 0 0" size="0.005"/>
      <site name="us_w_2" pos="-0.1 0 0" zaxis="-0.940 0.342 0" size="0.005"/>
      <site name="ir_w" pos="-0.1 0.05 0" zaxis="-1 0 0" size="0.005"/>
      <site name="touch_w" type="box" pos="-0.1 0 0" size="0.012 0.093 0.05" rgba="0 0 0 0"/>
      <site name="photo_w" pos="-0.1 -0.05 0.03" size="0.008" material="sensor"/>
    </body>
  </worldbody>
</mujoco>
