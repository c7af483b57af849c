# libFuzzer targets (the `fuzz` preset: clang, VISA_FUZZ=ON). Each has a seed corpus in
# corpus/<name without _fuzzer>/; deploy/run-tests.sh runs every target in its list for a
# bounded time and fails on any crash or sanitizer report.
visa_fuzzer(NAME canonicalize_fuzzer SOURCES canonicalize_fuzzer.cc LIBS visa::core)
visa_fuzzer(NAME nuscenes_reader_fuzzer SOURCES nuscenes_reader_fuzzer.cc LIBS visa::nuscenes)
visa_fuzzer(NAME submission_fuzzer SOURCES submission_fuzzer.cc LIBS visa::tracks visa::sim)
visa_fuzzer(NAME npy_fuzzer SOURCES npy_fuzzer.cc LIBS visa::trainer)
visa_fuzzer(NAME service_request_fuzzer SOURCES service_request_fuzzer.cc
            LIBS visa::server visa::storage visa::storage_testing)
