kiloservo_add_module(traj
  SOURCES via_point.cpp polynomial_trajectory.cpp segment_trajectory.cpp replanner.cpp
          smoothness.cpp plan.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io)
