add_executable(kiloservo_cli main.cpp config_command.cpp plan_command.cpp render_command.cpp detect_command.cpp
  calibrate_command.cpp encode_command.cpp
  simulate_command.cpp loop_summary.cpp
  camera_command.cpp run_command.cpp demo_command.cpp)
set_target_properties(kiloservo_cli PROPERTIES OUTPUT_NAME kiloservo RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}")
target_link_libraries(kiloservo_cli PRIVATE kiloservo::kiloservo CLI11::CLI11)
kiloservo_warnings(kiloservo_cli)
install(TARGETS kiloservo_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
target_link_libraries(kiloservo_cli PRIVATE nlohmann_json::nlohmann_json)
target_link_libraries(kiloservo_cli PRIVATE kiloservo::runtime)
