kiloservo_add_test(sim_tests SOURCES camera_simulator_test.cpp noise_and_profile_test.cpp
                   DEPS kiloservo::sim)
kiloservo_add_test(sim_xy_stage_test SOURCES xy_stage_test.cpp live_stage_test.cpp DEPS kiloservo::sim)
