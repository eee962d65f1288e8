kiloservo_add_module(core SOURCES random.cpp)
