pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx)

kiloservo_add_test(traj_polynomial_trajectory_test
  SOURCES polynomial_trajectory_test.cpp
  DEPS kiloservo::traj PkgConfig::GMPXX)
