cmake_minimum_required(VERSION 3.25)
project(visa VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(VISA_BUILD_TESTS "Build the tests" ON)
option(VISA_BUILD_BENCH "Build the benchmarks" ON)
option(VISA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(VISA_FUZZ "Build the libFuzzer targets (needs clang; implies VISA_SANITIZE)" OFF)
option(VISA_TSAN "Build with ThreadSanitizer" OFF)

# ccache, when installed, makes rebuilds across several work trees of the project cheap
# (with base_dir set in its config, the same file compiles once for all of them).
find_program(VISA_CCACHE ccache)
if(VISA_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${VISA_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${VISA_CCACHE})
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(VisaHelpers)
include(VisaLinkCheck)

find_package(Threads REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(CURL REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(nlohmann_json REQUIRED)
find_package(simdjson CONFIG REQUIRED)  # streaming parse of the nuScenes tables
# libzip for Occ3D labels.npz. Debian's libzip CMake config needs the zip tools installed, so
# pkg-config instead: the target is PkgConfig::LIBZIP.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET GLOBAL libzip)
find_package(OpenCVModules REQUIRED)  # cmake/FindOpenCVModules.cmake

if(VISA_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# One folder a component, in layer order (ARCHITECTURE.md; tests/layering_test.py enforces it).
add_subdirectory(core)
add_subdirectory(fileio)
add_subdirectory(imaging)
add_subdirectory(cli)
add_subdirectory(proto)
add_subdirectory(proto_convert)
add_subdirectory(storage)
add_subdirectory(nuscenes)
add_subdirectory(tracks)
add_subdirectory(vlm)
add_subdirectory(audit)
add_subdirectory(config)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(extract)
add_subdirectory(trainer)
add_subdirectory(fetch)
add_subdirectory(report)
add_subdirectory(sim)
add_subdirectory(app)
# The cluster recipes' publish step (a bank written locally, checked, copied to shared storage).
install(PROGRAMS deploy/publish-bank.sh DESTINATION bin RENAME visa-publish-bank COMPONENT tools)
add_subdirectory(python)
add_subdirectory(tests)
# bench/ always: with VISA_BUILD_BENCH off it defines only trainer_bench, whose --dump gives the
# frames the python_torch_peer test checks the PyTorch peer on (so CI's trees run that test).
add_subdirectory(bench)

# The losses, grounding and metrics link no gRPC, protobuf or SQLite, not even through another
# component: the audit sources that need them are visa::fetch (ARCHITECTURE.md, Layers).
visa_forbid_links(TARGET visa_trainer
  FORBID "grpc|protobuf|sqlite|^visa_(storage|client|proto|proto_convert|fetch|server)$"
  REASON "the maths component links no gRPC or SQLite; audit I/O belongs in visa::fetch")
# `visa audit` (the batch path) links the engine, not the gRPC front end: no server, no gRPC
# (ARCHITECTURE.md, Invariants).
visa_forbid_links(TARGET visa_app_audit
  FORBID "grpc|^visa_(server|client|proto|proto_convert|fetch)$"
  REASON "the audit command links the engine (visa::audit) and visa::config, not the server")
