# camera: frame sources (Aravis, the virtual GigE Vision camera, image files); the only code that
# includes <arv.h>.
pkg_check_modules(ARAVIS REQUIRED IMPORTED_TARGET aravis-0.8)
find_package(Threads REQUIRED)
kiloservo_add_module(camera
  SOURCES frame_source.cpp aravis_camera.cpp file_source.cpp virtual_camera.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::sim Threads::Threads
  PRIVATE_DEPS PkgConfig::ARAVIS)
