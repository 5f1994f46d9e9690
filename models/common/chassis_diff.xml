<!-- The differential-drive chassis of Rob1/Rob2 (robot.body=diff): the same 0.2 m square
     box, bumper pads and sensor sites as common/chassis.xml, but on a free joint ("root"): it
     moves and turns in the plane only through the contact forces of its wheels. Two driven
     wheels ("wheel_left" at +y, "wheel_right" at -y: the robot faces +x, east, at heading 0)
     of radius 0.03 m on a 0.16 m track, hinge joints driven by velocity servos (torque-limited,
     so a wheel can slip), rubber on the floor (friction 1.0, condim 3); two frictionless
     spherical casters (condim 1) fore and aft. Wheels and casters collide only with the floor
     (contype/conaffinity 2; robot/world.py turns the floor's collisions on for this body).
     Figures: chassis 2 kg, wheels 0.05 kg each, gearbox armature 5e-4 kg m^2 (a micro gearmotor rotor, ~5e-8 kg m^2, through a 100:1 gearbox). -->
<mujoco>
  <worldbody>
    <body name="chassis" pos="0 0 0.08">
      <freejoint name="root"/>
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
      <!-- Casters: frictionless spheres whose bottoms sit 1 mm above the wheels' (z = -0.079
           from the centre): the wheels carry the weight (grip to brake and turn), a caster
           only stops the chassis from tipping on its axle. -->
      <geom name="caster_front" type="sphere" pos="0.075 0 -0.064" size="0.015" mass="0.02"
            material="chassis" contype="2" conaffinity="2" condim="1" priority="2"/>
      <geom name="caster_back" type="sphere" pos="-0.075 0 -0.064" size="0.015" mass="0.02"
            material="chassis" contype="2" conaffinity="2" condim="1" priority="2"/>
      <body name="wheel_left" pos="0 0.08 -0.05">
        <joint name="wheel_left" type="hinge" axis="0 1 0" armature="0.0005" damping="0"/>
        <geom name="wheel_left" type="sphere" size="0.03" mass="0.05" material="sensor"
              contype="2" conaffinity="2" condim="3" friction="1 0.005 0.0001" priority="2"/>
      </body>
      <body name="wheel_right" pos="0 -0.08 -0.05">
        <joint name="wheel_right" type="hinge" axis="0 1 0" armature="0.0005" damping="0"/>
        <geom name="wheel_right" type="sphere" size="0.03" mass="0.05" material="sensor"
              contype="2" conaffinity="2" condim="3" friction="1 0.005 0.0001" priority="2"/>
      </body>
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
