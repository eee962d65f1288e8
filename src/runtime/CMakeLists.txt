# runtime: the 1 kHz loop on frame arrival, real-time settings, latency figures, the logging thread.
kiloservo_add_module(runtime
  SOURCES host_steal.cpp realtime.cpp runtime.cpp
  PUBLIC_DEPS kiloservo::core kiloservo::io kiloservo::control kiloservo::camera)
