kiloservo_add_test(calib_tests SOURCES telecentric_camera_test.cpp DEPS kiloservo::calib)
kiloservo_add_test(calib_pattern_tests
  SOURCES pattern_calibration_test.cpp
  DEPS kiloservo::calib kiloservo::sim kiloservo::detect)
kiloservo_add_test(calib_file_tests SOURCES calibration_file_test.cpp DEPS kiloservo::calib)
