# Benchmarks: one program per concept, added by the modules.
find_package(benchmark REQUIRED)

# detect: accuracy against exact ground truth (a table) and speed (Google Benchmark), with
# OpenCV's pipeline beside them when OpenCV is installed.
find_package(OpenCV QUIET COMPONENTS core imgproc)
add_executable(detect_accuracy detect_accuracy.cpp)
target_link_libraries(detect_accuracy PRIVATE kiloservo::detect kiloservo::sim)
kiloservo_warnings(detect_accuracy)
if(OpenCV_FOUND)
  target_link_libraries(detect_accuracy PRIVATE ${OpenCV_LIBS})
  target_include_directories(detect_accuracy SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_compile_definitions(detect_accuracy PRIVATE KILOSERVO_HAVE_OPENCV)
endif()

# traj: via-point polynomial solve/evaluate and re-planning, beside the raw-time Vandermonde LU.
add_executable(traj_benchmark traj_benchmark.cpp)
target_link_libraries(traj_benchmark PRIVATE kiloservo::traj benchmark::benchmark Eigen3::Eigen)
kiloservo_warnings(traj_benchmark)

add_executable(camera_simulator_benchmark camera_simulator_benchmark.cpp)
target_link_libraries(camera_simulator_benchmark PRIVATE kiloservo::sim benchmark::benchmark)
kiloservo_warnings(camera_simulator_benchmark)

add_executable(detect_benchmark detect_benchmark.cpp)
target_link_libraries(detect_benchmark PRIVATE kiloservo::detect kiloservo::sim benchmark::benchmark)
kiloservo_warnings(detect_benchmark)
if(OpenCV_FOUND)
  target_link_libraries(detect_benchmark PRIVATE ${OpenCV_LIBS})
  target_include_directories(detect_benchmark SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
  target_compile_definitions(detect_benchmark PRIVATE KILOSERVO_HAVE_OPENCV)
endif()

# detect: tracking detection (windows around predicted edges) beside full-frame detection.
add_executable(tracking_benchmark tracking_benchmark.cpp)
target_link_libraries(tracking_benchmark PRIVATE kiloservo::detect kiloservo::sim benchmark::benchmark)
kiloservo_warnings(tracking_benchmark)

# control: the closed loop in simulation against real time, beside its renderer and plant alone.
add_executable(closed_loop_benchmark closed_loop_benchmark.cpp)
target_link_libraries(closed_loop_benchmark PRIVATE kiloservo::control benchmark::benchmark)
kiloservo_warnings(closed_loop_benchmark)
