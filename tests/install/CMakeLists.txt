# A tiny consumer of the installed kiloservo: CI builds it against `cmake --install` output.
cmake_minimum_required(VERSION 3.25)
project(kiloservo_consumer LANGUAGES CXX)
find_package(kiloservo REQUIRED)
add_executable(kiloservo_consumer main.cpp)
target_link_libraries(kiloservo_consumer PRIVATE kiloservo::kiloservo)
