kiloservo_add_test(cli_tests SOURCES cli_test.cpp DEPS)
add_dependencies(cli_tests kiloservo_cli)
