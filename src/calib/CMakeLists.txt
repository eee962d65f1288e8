kiloservo_add_module(calib
  SOURCES telecentric_camera.cpp lattice_indexing.cpp pattern_calibration.cpp calibration_file.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::detect
  PRIVATE_DEPS Eigen3::Eigen tomlplusplus::tomlplusplus)
