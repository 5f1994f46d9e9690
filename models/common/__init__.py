"""The MJCF pieces shared by the robot models (chassis, sensors, materials)."""
