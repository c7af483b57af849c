# libFuzzer targets (the `fuzz` preset: clang, VISA_FUZZ=ON). Each has a seed corpus in
# corpus/<name without _fuzzer>/; deploy/run-tests.sh runs every target in its list for a
# bounded time and fails on any crash or sanitizer report.
visa_fuzzer(NAME canonicalize_fuzzer SOURCES canonicalize_fuzzer.cc LIBS visa::core)
