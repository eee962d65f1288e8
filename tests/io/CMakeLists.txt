kiloservo_add_test(io_tests SOURCES image_file_test.cpp config_schema_test.cpp DEPS kiloservo::io PNG::PNG)
