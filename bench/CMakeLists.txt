# Benchmarks: one program per concept, added by the modules.
