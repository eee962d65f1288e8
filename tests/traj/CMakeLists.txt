pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx)

kiloservo_add_test(traj_polynomial_trajectory_test
  SOURCES polynomial_trajectory_test.cpp
  DEPS kiloservo::traj PkgConfig::GMPXX)

kiloservo_add_test(traj_segment_trajectory_test
  SOURCES segment_trajectory_test.cpp
  DEPS kiloservo::traj)

kiloservo_add_test(traj_replanner_test
  SOURCES replanner_test.cpp
  DEPS kiloservo::traj)

kiloservo_add_test(traj_plan_test
  SOURCES plan_test.cpp csv_test.cpp
  DEPS kiloservo::traj)
if(TARGET kiloservo_cli)
  add_dependencies(traj_plan_test kiloservo_cli)
endif()
