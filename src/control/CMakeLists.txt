kiloservo_add_module(control
  SOURCES control_config.cpp pid.cpp loop_margins.cpp stop_and_go.cpp constant_velocity.cpp
          closed_loop.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::calib kiloservo::detect kiloservo::encoder
              kiloservo::traj kiloservo::sim
  PRIVATE_DEPS Eigen3::Eigen)
