# Benchmarks: run on demand (bench/run), never in ctest. Each prints its figures beside targets.

# Canonicalization of VLM answers (issue 3): answers/s on one core beside the 50,000/s target.
add_executable(canonicalize_bench canonicalize_bench.cc)
target_link_libraries(canonicalize_bench PRIVATE visa::core)
visa_strict(canonicalize_bench)
