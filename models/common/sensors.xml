<!-- MuJoCo sensors of the chassis, read by name in robot/sim.py. Rangefinders have no cutoff
     here: the sensor layer clips to each modality's range and treats -1 (no hit) as "nothing
     in range". -->
<mujoco>
  <sensor>
    <rangefinder name="us_n_0" site="us_n_0"/>
    <rangefinder name="us_n_1" site="us_n_1"/>
    <rangefinder name="us_n_2" site="us_n_2"/>
    <rangefinder name="us_e_0" site="us_e_0"/>
    <rangefinder name="us_e_1" site="us_e_1"/>
    <rangefinder name="us_e_2" site="us_e_2"/>
    <rangefinder name="us_s_0" site="us_s_0"/>
    <rangefinder name="us_s_1" site="us_s_1"/>
    <rangefinder name="us_s_2" site="us_s_2"/>
    <rangefinder name="us_w_0" site="us_w_0"/>
    <rangefinder name="us_w_1" site="us_w_1"/>
    <rangefinder name="us_w_2" site="us_w_2"/>
    <rangefinder name="ir_n" site="ir_n"/>
    <rangefinder name="ir_e" site="ir_e"/>
    <rangefinder name="ir_s" site="ir_s"/>
    <rangefinder name="ir_w" site="ir_w"/>
    <touch name="touch_n" site="touch_n"/>
    <touch name="touch_e" site="touch_e"/>
    <touch name="touch_s" site="touch_s"/>
    <touch name="touch_w" site="touch_w"/>
  </sensor>
</mujoco>
