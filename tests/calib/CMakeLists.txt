kiloservo_add_test(calib_tests SOURCES telecentric_camera_test.cpp DEPS kiloservo::calib)
