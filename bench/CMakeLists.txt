# Benchmarks: run on demand (bench/run), never in ctest. Each prints its figures beside targets.

# The include root of the benchmarks' shared headers ("bench/cpu_time.h", ...), and the
# link every benchmark main makes (flags and progress from cli/).
add_library(visa_bench_support INTERFACE)
visa_include_root(visa_bench_support INTERFACE)
target_link_libraries(visa_bench_support INTERFACE visa::cli)

# Grounding + the three VISA losses + gradient for a 200x200x16 frame with 60 boxes.
add_executable(trainer_bench trainer_bench.cc)
target_link_libraries(trainer_bench PRIVATE visa_bench_support visa::trainer visa::cli)
visa_strict(trainer_bench)
if(TARGET visa_python AND VISA_BUILD_TESTS)
  add_dependencies(visa_python trainer_bench)  # the frames of python_torch_peer
endif()
if(NOT VISA_BUILD_BENCH)
  return()  # the rest is built on demand only (the default preset builds it)
endif()

# Canonicalization of VLM answers : answers/s on one core beside the 50,000/s target.
add_executable(canonicalize_bench canonicalize_bench.cc)
target_link_libraries(canonicalize_bench PRIVATE visa_bench_support visa::core)
visa_strict(canonicalize_bench)

# VLM client throughput against the simulator.
add_executable(vlm_client_bench vlm_client_bench.cc)
target_link_libraries(vlm_client_bench PRIVATE visa_bench_support visa::vlm visa::sim visa::testing
                      visa::cli)
target_compile_definitions(vlm_client_bench PRIVATE VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(vlm_client_bench visa_vlm_sim_bin)
visa_strict(vlm_client_bench)

# The least CPU of audit generation with the libraries alone (image check, libcurl, SQLite),
# the floor bench/run prints beside the generation rows.
add_executable(generation_floor generation_floor.cc)
target_link_libraries(generation_floor PRIVATE visa_bench_support visa::audit visa::vlm
                      visa::vlm_floor visa::extract visa::storage_testing visa::storage_floor)
visa_strict(generation_floor)

# The audit bank: insert, lookups, batch get, bytes per record.
add_executable(bank_bench bank_bench.cc)
target_link_libraries(bank_bench PRIVATE visa_bench_support visa::storage visa::storage_testing visa::storage_floor
                      visa::cli)
visa_strict(bank_bench)

# The audit service: BatchGetAudits latency/throughput and end-to-end generation.
add_executable(service_bench service_bench.cc)
target_link_libraries(service_bench PRIVATE visa_bench_support visa::server visa::client visa_service_harness)
visa_strict(service_bench)
add_dependencies(service_bench visa_vlm_sim_bin)

# BatchGetAudits p99 with and without 600 WatchProgress watchers, on a bank of 300,000 rows.
add_executable(watch_bench watch_bench.cc)
target_link_libraries(watch_bench PRIVATE visa_bench_support visa::server visa::client visa_service_harness)
visa_strict(watch_bench)

# VisaLoss forward + backward on GaussianWorld's (2, 18, 200, 200, 16) ce_input.
if(VISA_PYTHON)
  add_custom_target(python_visa_loss_bench
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${CMAKE_BINARY_DIR}/python
            ${VISA_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python_visa_loss_bench.py
    DEPENDS visa_python USES_TERMINAL)
endif()
# nuScenes: reader (load time, peak memory), geometry pass (<= 60 s), image pass (>= 60 img/s/core).
add_executable(nuscenes_bench nuscenes_bench.cc)
target_link_libraries(nuscenes_bench PRIVATE visa_bench_support visa::extract visa::sim visa::testing
                      visa::cli)
visa_strict(nuscenes_bench)

# The pieces bench/run compares with the Python baselines (bench/baselines/).
# The extraction geometry alone (projection, tight box, visible corners), pairs per CPU-second.
add_executable(geometry_bench geometry_bench.cc)
target_link_libraries(geometry_bench PRIVATE visa_bench_support visa::extract visa::sim visa::testing
                      visa::cli)
visa_strict(geometry_bench)
# BatchGetAudits under 1..64 concurrent clients against a running `visa serve`.
add_executable(query_bench query_bench.cc)
target_link_libraries(query_bench PRIVATE visa_bench_support visa::client visa::cli)
visa_strict(query_bench)
# The prompt and decoding settings of the audit server's VLM requests, as JSON.
add_executable(print_audit_request print_audit_request.cc)
target_link_libraries(print_audit_request PRIVATE visa_bench_support visa::core visa::vlm)
visa_strict(print_audit_request)

# Everything bench/run needs, in one build command:
#   cmake --build build -j2 --target bench_tools
add_custom_target(bench_tools DEPENDS visa visa_vlm_sim_bin visa_gen_dataset canonicalize_bench
  bank_bench service_bench vlm_client_bench trainer_bench nuscenes_bench geometry_bench
  query_bench print_audit_request generation_floor watch_bench
  visa_noisy_detections)
