kiloservo_add_test(control_tests
  SOURCES pid_test.cpp loop_margins_test.cpp stop_and_go_test.cpp constant_velocity_test.cpp
          closed_loop_test.cpp
  DEPS kiloservo::control)
