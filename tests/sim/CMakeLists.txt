kiloservo_add_test(sim_tests SOURCES camera_simulator_test.cpp DEPS kiloservo::sim)
