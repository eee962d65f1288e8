kiloservo_add_test(config_tests SOURCES config_test.cpp DEPS kiloservo::kiloservo)
