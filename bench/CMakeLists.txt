# Benchmarks: run on demand (bench/run), never in ctest. Each prints its figures beside targets.

# Canonicalization of VLM answers (issue 3): answers/s on one core beside the 50,000/s target.
add_executable(canonicalize_bench canonicalize_bench.cc)
target_link_libraries(canonicalize_bench PRIVATE visa::core)
visa_strict(canonicalize_bench)

# Issue 9: grounding + the three VISA losses + gradient for a 200x200x16 frame with 60 boxes.
add_executable(trainer_bench trainer_bench.cc)
target_link_libraries(trainer_bench PRIVATE visa::trainer)
visa_strict(trainer_bench)
