# Project-wide helpers. Flags are usage requirements on targets, never global.

# The git revision, regenerated at every build into gen/visa_git_revision.h (target
# visa_git_revision), for `visa version`.
set(VISA_GEN_DIR ${CMAKE_BINARY_DIR}/gen)
add_custom_target(visa_git_revision
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${VISA_GEN_DIR}/visa_git_revision.h
          -P ${CMAKE_SOURCE_DIR}/cmake/GitRevision.cmake
  BYPRODUCTS ${VISA_GEN_DIR}/visa_git_revision.h)

# An interface target that carries the sanitizer flags, linked by every project target.
#   VISA_SANITIZE  AddressSanitizer + UndefinedBehaviorSanitizer (the `asan` preset with gcc;
#                  the `ci` preset with clang, together with VISA_FUZZ: every test and every
#                  fuzz target in one tree)
#   VISA_FUZZ      clang only: libFuzzer's coverage instrumentation on every project target, so a
#                  fuzz target finds bugs in the libraries it links (the `fuzz` preset: only the
#                  fuzz targets)
#   VISA_TSAN      ThreadSanitizer (the `tsan` preset)
add_library(visa_build_flags INTERFACE)
if(VISA_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "VISA_FUZZ needs clang (use the fuzz or ci preset)")
endif()
if(VISA_TSAN AND (VISA_SANITIZE OR VISA_FUZZ))
  message(FATAL_ERROR "VISA_TSAN cannot be combined with VISA_SANITIZE or VISA_FUZZ")
endif()
# libFuzzer's coverage instrumentation (every comparison traced) where a fuzz target can reach:
# the libraries and the fuzz targets, not tests or tools, and not a library that sets
# VISA_FUZZ_COVERAGE OFF (hot code no fuzz target links: it costs the tests minutes).
set(visa_fuzz_reaches "$<OR:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,STATIC_LIBRARY>,\
$<BOOL:$<TARGET_PROPERTY:VISA_FUZZ_TARGET>>>")
set(visa_fuzz_opted_out "$<STREQUAL:$<TARGET_PROPERTY:VISA_FUZZ_COVERAGE>,OFF>")
set(visa_fuzz_coverage
    "$<AND:$<BOOL:${VISA_FUZZ}>,${visa_fuzz_reaches},$<NOT:${visa_fuzz_opted_out}>>")
set(visa_opt "$<TARGET_PROPERTY:VISA_SANITIZED_OPT>")  # empty: the default, 1
if(VISA_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # -O1 with line tables only: readable stacks at a fraction of the compile time of full debug
  # information. A target's VISA_SANITIZED_OPT property overrides the level: visa_test() sets 0
  # (a test's own code is not where the time goes at run time, and -O0 compiles it in 60% of the
  # time), and code whose speed the tests feel sets 2 (the trainer's Eigen arithmetic). vptr
  # checks need the C++ part of the UBSan runtime, which a Python extension module cannot link;
  # every other check stays on.
  target_compile_options(visa_build_flags INTERFACE
    -fsanitize=address,undefined -fno-sanitize=vptr -fno-omit-frame-pointer
    -fno-sanitize-recover=all $<${visa_fuzz_coverage}:-fsanitize=fuzzer-no-link>
    -O$<IF:$<STREQUAL:${visa_opt},>,1,${visa_opt}>
    -gline-tables-only)
  target_link_options(visa_build_flags INTERFACE -fsanitize=address,undefined -fno-sanitize=vptr)
  # One shared ASan runtime for executables and the Python extension alike: the interpreter
  # preloads it to import the extension (python/CMakeLists.txt), and the project's programs
  # that a Python test starts inherit the preload without a second, conflicting runtime.
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libclang_rt.asan-x86_64.so
                  OUTPUT_VARIABLE VISA_ASAN_RUNTIME OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(VISA_ASAN_RUNTIME ${VISA_ASAN_RUNTIME} CACHE INTERNAL "The shared ASan runtime")
  get_filename_component(visa_asan_dir ${VISA_ASAN_RUNTIME} DIRECTORY)
  # A libFuzzer target links the static runtime instead (VISA_STATIC_ASAN, set by visa_fuzzer()):
  # libFuzzer's link puts libstdc++ ahead of a shared runtime, which ASan refuses at start-up.
  set(visa_shared_asan "-shared-libasan;LINKER:-rpath,${visa_asan_dir}")
  target_link_options(visa_build_flags INTERFACE
    "$<$<NOT:$<BOOL:$<TARGET_PROPERTY:VISA_STATIC_ASAN>>>:${visa_shared_asan}>")
elseif(VISA_SANITIZE)
  target_compile_options(visa_build_flags INTERFACE
    -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(visa_build_flags INTERFACE -fsanitize=address,undefined)
elseif(VISA_FUZZ)
  target_compile_options(visa_build_flags INTERFACE
    -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(visa_build_flags INTERFACE -fsanitize=address,undefined)
endif()
if(VISA_TSAN)
  target_compile_options(visa_build_flags INTERFACE -fsanitize=thread -fno-omit-frame-pointer
    -O$<IF:$<STREQUAL:${visa_opt},>,1,${visa_opt}> -gline-tables-only)
  target_link_options(visa_build_flags INTERFACE -fsanitize=thread)
endif()

# Warnings as errors on project code (not on generated code).
function(visa_strict target)
  # -Wno-restrict: GCC 12's false positive on std::string concatenation at -O3 (GCC bug 105329).
  # -Wthread-safety (clang): members marked VISA_GUARDED_BY are only touched under their
  # visa::Mutex (core/mutex.h); the ci and tsan presets build with clang, so CI checks it.
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror
    $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict> $<$<CXX_COMPILER_ID:Clang>:-Wthread-safety>)
  target_link_libraries(${target} PRIVATE visa_build_flags)
endfunction()

# Every unit-labelled test executable, so CI can build just those under the sanitizers, and
# every one labelled server (the service, its workers and the VLM client) or threads (other code
# that runs on several threads: the bank's pools and watcher), which CI builds and runs under
# ThreadSanitizer (the tsan preset).
add_custom_target(visa_unit_tests)
add_custom_target(visa_tsan_tests)

# visa_test(NAME name SOURCES a.cc b.cc LIBS x y [LABELS l...] [TIMEOUT s])
# A GoogleTest executable whose cases each show by name in ctest. LABELS default to unit. In
# the sanitizer builds it compiles at -O0 (VISA_SANITIZED_OPT, see visa_build_flags).
function(visa_test)
  cmake_parse_arguments(T "" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  if(NOT VISA_BUILD_TESTS)
    return()
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  # After the default label: a test without LABELS is a unit test and must be built too.
  if("unit" IN_LIST T_LABELS)
    add_dependencies(visa_unit_tests ${T_NAME})
  endif()
  if("server" IN_LIST T_LABELS OR "threads" IN_LIST T_LABELS)
    add_dependencies(visa_tsan_tests ${T_NAME})
  endif()
  visa_strict(${T_NAME})
  set_target_properties(${T_NAME} PROPERTIES VISA_SANITIZED_OPT 0)
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  gtest_discover_tests(${T_NAME}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR}
    PROPERTIES TIMEOUT ${T_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
  # List-valued properties cannot go through gtest_discover_tests(PROPERTIES): it flattens them
  # (gitlab.kitware.com/cmake/cmake/-/issues/17812), so only the first label and the first
  # variable would arrive. ctest runs this file after the discovered tests' own, when
  # ${T_NAME}_TESTS holds their names. COST (the timeout) makes a fresh ctest, with no timings of
  # earlier runs, start the long tests first. VISA_TEST_DATA_DIR: the real data of tests/data.
  set(env "VISA_TEST_DATA_DIR=${CMAKE_SOURCE_DIR}/tests/data" "VISA_BUILD_DIR=${CMAKE_BINARY_DIR}"
          "VISA_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
  set(props ${CMAKE_CURRENT_BINARY_DIR}/${T_NAME}_properties.cmake)
  file(WRITE ${props}
    "if(${T_NAME}_TESTS)\n"
    "  set_tests_properties(\${${T_NAME}_TESTS} PROPERTIES\n"
    "    LABELS [==[${T_LABELS}]==] ENVIRONMENT [==[${env}]==] COST ${T_TIMEOUT})\n"
    "endif()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${props})
endfunction()

# visa_fuzzer(NAME name SOURCES a.cc LIBS x y)
# A libFuzzer executable (only with VISA_FUZZ); deploy/run-tests.sh lists the targets it runs.
function(visa_fuzzer)
  cmake_parse_arguments(F "" "NAME" "SOURCES;LIBS" ${ARGN})
  if(NOT VISA_FUZZ)
    return()
  endif()
  add_executable(${F_NAME} ${F_SOURCES})
  visa_strict(${F_NAME})
  target_link_libraries(${F_NAME} PRIVATE ${F_LIBS})
  target_link_options(${F_NAME} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${F_NAME} PROPERTIES VISA_STATIC_ASAN ON VISA_FUZZ_TARGET ON)
endfunction()

# visa_include_root(target [INTERFACE])
# Gives `target` an include root of its own: ${CMAKE_BINARY_DIR}/include/<target>/ holding one
# symbolic link, <folder> -> the source folder of the calling CMakeLists.txt. So
# `#include "storage/bank.h"` compiles only in code that links visa::storage: the repository
# root is on no include path, and a header of a component a target does not link is not found.
function(visa_include_root target)
  cmake_parse_arguments(R "INTERFACE" "" "" ${ARGN})
  file(RELATIVE_PATH rel ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  set(root ${CMAKE_BINARY_DIR}/include/${target})
  get_filename_component(parent ${root}/${rel} DIRECTORY)
  file(MAKE_DIRECTORY ${parent})
  if(IS_SYMLINK ${root}/${rel})
    file(READ_SYMLINK ${root}/${rel} current)
  endif()
  if(NOT "${current}" STREQUAL "${CMAKE_CURRENT_SOURCE_DIR}")
    file(REMOVE ${root}/${rel})
    file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR} ${root}/${rel} SYMBOLIC)
  endif()
  if(R_INTERFACE)
    target_include_directories(${target} INTERFACE ${root})
  else()
    target_include_directories(${target} PUBLIC ${root})
  endif()
endfunction()

# visa_library(NAME visa_x ALIAS x SOURCES a.cc b.cc [PUBLIC deps...] [PRIVATE deps...])
# A component's static library, visa::x: its own include root (visa_include_root), its
# dependencies, and the project's warnings and sanitizer flags (visa_strict).
function(visa_library)
  cmake_parse_arguments(L "" "NAME;ALIAS" "SOURCES;PUBLIC;PRIVATE" ${ARGN})
  add_library(${L_NAME} STATIC ${L_SOURCES})
  add_library(visa::${L_ALIAS} ALIAS ${L_NAME})
  visa_include_root(${L_NAME})
  target_link_libraries(${L_NAME} PUBLIC ${L_PUBLIC} PRIVATE ${L_PRIVATE})
  visa_strict(${L_NAME})
endfunction()

# Where the product's executables land (build/bin/visa, visa_vlm_sim, visa_gen_dataset,
# visa_train_demo), as `cmake --install` puts them side by side in <prefix>/bin: `visa demo`
# finds its tools beside itself in either.
set(VISA_BIN_DIR ${CMAKE_BINARY_DIR}/bin)

# visa_tool(NAME name SOURCES main.cc LIBS x y [OUTPUT_NAME n])
# An installed executable of the product, in VISA_BIN_DIR.
function(visa_tool)
  cmake_parse_arguments(T "" "NAME;OUTPUT_NAME" "SOURCES;LIBS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS})
  set_target_properties(${T_NAME} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${VISA_BIN_DIR})
  if(T_OUTPUT_NAME)
    set_target_properties(${T_NAME} PROPERTIES OUTPUT_NAME ${T_OUTPUT_NAME})
  endif()
  visa_strict(${T_NAME})
  install(TARGETS ${T_NAME} RUNTIME DESTINATION bin COMPONENT tools)
endfunction()
