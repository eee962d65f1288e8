kiloservo_add_module(traj
  SOURCES via_point.cpp polynomial_trajectory.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io)
