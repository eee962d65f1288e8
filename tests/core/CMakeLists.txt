kiloservo_add_test(core_tests SOURCES random_test.cpp expected_test.cpp spsc_ring_test.cpp kth_smallest_test.cpp DEPS kiloservo::core)
