# The `visa` Python package (python/visa): the pybind11 extension visa._core over the trainer,
# the PyTorch loss (visa.torch), the audit fetchers and a gRPC client generated from proto/.
# Assembled in ${CMAKE_BINARY_DIR}/python/visa (PYTHONPATH=build/python to use it in place);
# `cmake --install build --component python` copies it into the system Python's dist-packages.
#
# The interpreter is /usr/bin/python3 (Debian's, which has python3-torch and the gRPC tools),
# not whatever python3 is first on PATH; pass -DPython_EXECUTABLE=... to choose another.

if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
set(visa_python_default OFF)
if(Python_FOUND)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG QUIET)
  # Under ASan only with clang's shared runtime, which the interpreter preloads (below); never
  # under ThreadSanitizer, which cannot be loaded into a running interpreter.
  if(pybind11_FOUND AND NOT VISA_TSAN AND (VISA_ASAN_RUNTIME OR NOT (VISA_SANITIZE OR VISA_FUZZ)))
    set(visa_python_default ON)
  endif()
endif()
# The C++ beside the bindings (two-pass gathered frames, audit sources), a library of its own so
# that its unit test also runs under the sanitizers.
visa_library(NAME visa_python_glue ALIAS python_glue SOURCES gathered_frame.cc py_audit_source.cc
  PUBLIC visa::fetch visa::trainer visa::core)
visa_test(NAME python_glue_test SOURCES gathered_frame_test.cc py_audit_source_test.cc
          LIBS visa::python_glue)

option(VISA_PYTHON "Build the visa Python package (needs pybind11-dev and python3-dev)"
       ${visa_python_default})
if(NOT VISA_PYTHON)
  message(STATUS "visa Python package: off (pybind11 found: ${pybind11_FOUND}, "
                 "Python dev headers found: ${Python_FOUND})")
  return()
endif()
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "VISA_PYTHON is ON but pybind11 or the Python headers are missing "
                      "(run deploy/setup.sh)")
endif()
# The Python gRPC code comes from the project's protoc (3.21, which knows proto3 `optional`) and
# protobuf-compiler-grpc's grpc_python_plugin: grpc_tools' bundled protoc in Debian 12 is 3.5.1
# and rejects audit_service.proto.
find_program(VISA_GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
message(STATUS "visa Python package: on, for ${Python_EXECUTABLE} (${Python_VERSION})")
set(VISA_PYTHON_EXECUTABLE ${Python_EXECUTABLE} CACHE INTERNAL "The interpreter of the visa package")

set(pkg_dir ${CMAKE_BINARY_DIR}/python/visa)

# The extension links static project libraries, which must then be position independent
# (visa_client and visa_proto_convert are so always). The gRPC path is the small visa::client,
# not the command line (visa::app: OpenCV, the server).
set_target_properties(visa_core visa_fileio visa_trainer visa_fetch visa_storage visa_nuscenes
                      visa_tracks
                      visa_proto visa_client visa_proto_convert visa_python_glue
                      PROPERTIES POSITION_INDEPENDENT_CODE ON)
pybind11_add_module(visa_python_core MODULE core_module.cc core_types.cc)
set_target_properties(visa_python_core PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY
                                                                   ${pkg_dir})
target_link_libraries(visa_python_core PRIVATE visa::python_glue visa::storage visa::nuscenes
                                               visa::tracks visa::trainer visa::fetch)
visa_strict(visa_python_core)

# The pure Python sources, copied beside the extension, with the type stubs of the extension
# (_core.pyi) and the PEP 561 marker (py.typed); _version.py holds the project's version.
set(py_sources __init__.py torch.py fetch.py client.py errors.py _core.pyi py.typed)
file(CONFIGURE OUTPUT ${pkg_dir}/_version.py
     CONTENT "__version__ = \"${PROJECT_VERSION}\"  # the CMake project's version (visa version)\n")
set(py_outputs)
foreach(f ${py_sources})
  add_custom_command(OUTPUT ${pkg_dir}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/visa/${f}
            ${pkg_dir}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/visa/${f})
  list(APPEND py_outputs ${pkg_dir}/${f})
endforeach()

# The gRPC client: the same proto/ files as the C++ code. The proto package visa.v1 lands in
# visa/v1/ of this package.
file(GLOB proto_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/proto/visa/v1/*.proto)
set(proto_outputs ${pkg_dir}/v1/__init__.py)
foreach(p ${proto_files})
  get_filename_component(stem ${p} NAME_WE)
  list(APPEND proto_outputs ${pkg_dir}/v1/${stem}_pb2.py ${pkg_dir}/v1/${stem}_pb2_grpc.py)
endforeach()
add_custom_command(OUTPUT ${proto_outputs}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${pkg_dir}/v1
  COMMAND protobuf::protoc --plugin=protoc-gen-grpc_python=${VISA_GRPC_PYTHON_PLUGIN}
          --proto_path=${PROJECT_SOURCE_DIR}/proto
          --python_out=${CMAKE_BINARY_DIR}/python --grpc_python_out=${CMAKE_BINARY_DIR}/python
          ${proto_files}
  COMMAND ${CMAKE_COMMAND} -E touch ${pkg_dir}/v1/__init__.py
  DEPENDS ${proto_files} protobuf::protoc
  COMMENT "protoc: the Python gRPC client")
add_custom_target(visa_python ALL DEPENDS ${py_outputs} ${proto_outputs} visa_python_core)

# Install into the interpreter's platform site directory (Debian: /usr/local/lib/python3.X/
# dist-packages), or VISA_PYTHON_INSTALL_DIR.
execute_process(COMMAND ${Python_EXECUTABLE} -c
                        "import sysconfig; print(sysconfig.get_path('platlib'))"
                OUTPUT_VARIABLE platlib OUTPUT_STRIP_TRAILING_WHITESPACE)
set(VISA_PYTHON_INSTALL_DIR ${platlib} CACHE PATH "Where `cmake --install` puts the visa package")
install(DIRECTORY ${pkg_dir} DESTINATION ${VISA_PYTHON_INSTALL_DIR} COMPONENT python
        PATTERN __pycache__ EXCLUDE)

# pytest from ctest, one test per file. A file that collects no test makes pytest exit 5 and a
# skip prints "skipped": both fail the ctest test, so "nothing ran" never passes.
function(visa_pytest name file label)
  if(NOT VISA_BUILD_TESTS)
    return()
  endif()
  add_test(NAME ${name}
    COMMAND ${Python_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider
            ${CMAKE_CURRENT_SOURCE_DIR}/tests/${file}
    WORKING_DIRECTORY ${CMAKE_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES LABELS ${label} TIMEOUT 300
    FAIL_REGULAR_EXPRESSION "[0-9]+ skipped;no tests ran"
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;PYTHONDONTWRITEBYTECODE=1;VISA_TEST_DATA_DIR=${CMAKE_SOURCE_DIR}/tests/data;VISA_BUILD_DIR=${CMAKE_BINARY_DIR};VISA_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
  if(VISA_SANITIZE)
    # The extension is instrumented; the interpreter is not, so it preloads the runtime. Leak
    # checking is off: CPython and torch keep their allocations until exit by design.
    set_property(TEST ${name} APPEND PROPERTY ENVIRONMENT
                 "LD_PRELOAD=${VISA_ASAN_RUNTIME}" "ASAN_OPTIONS=detect_leaks=0")
  endif()
endfunction()
visa_pytest(python_gradcheck test_gradcheck.py unit)
visa_pytest(python_training_loop test_training_loop.py unit)
visa_pytest(python_audit_sources test_audit_sources.py e2e)
visa_pytest(python_grpc_client test_grpc_client.py unit)
visa_pytest(python_install test_install.py e2e)
visa_pytest(python_matches_visa_loss test_matches_visa_loss.py e2e)
# The PyTorch peer of bench/run (bench/baselines/visa_torch.py) equals the C++ core first.
visa_pytest(python_torch_peer test_torch_peer.py unit)
# frames_from_nuscenes on a generated dataset against the devkit's construction in numpy.
visa_pytest(python_nuscenes_frames test_nuscenes_frames.py e2e)
# frames_from_nuscenes(tracks=...): a tracking file's boxes in place of the annotations.
visa_pytest(python_tracked_frames test_tracked_frames.py e2e)
# A real `visa serve` (on a bank that `visa audit` filled from the simulator) read through
# AuditSource.from_server and the Python gRPC client.
visa_pytest(python_from_server test_from_server.py e2e)
# Sources opened on a `visa serve` that audits (and on its bank) before the audits exist see
# them after their miss lifetime or refresh().
visa_pytest(python_audits_arriving test_audits_arriving.py e2e)
# visa.client against a real `visa serve` and TLS / size-limit servers of its own, with the
# extension made unimportable; its instance_key against the C++ one.
visa_pytest(python_client test_client.py e2e)
# Frame, Box, Options: pickling (DataLoader workers, mp.spawn), reprs; no torch in `import visa`
# nor in the extension's dynamic dependencies.
visa_pytest(python_types test_types.py unit)
# The DDP recipe (python/examples/ddp_train.py): torchrun, 2 ranks on gloo against one server.
visa_pytest(python_ddp test_ddp.py e2e)
# docs/pytorch.md's OccWorld and GaussianWorld snippets, run on tensors of those codebases.
visa_pytest(python_codebase_snippets test_codebase_snippets.py unit)
# `pip install --no-build-isolation ./python` into a fresh venv, reusing this build tree; the
# installed package from outside the repository: audits from `visa serve`, VisaLoss, the DDP
# recipe; then `pip uninstall`.
visa_pytest(python_pip_install test_pip_install.py e2e)
if(VISA_BUILD_TESTS)
  set_tests_properties(python_ddp python_pip_install PROPERTIES TIMEOUT 900)
endif()
if(VISA_BUILD_TESTS)
  add_executable(visa_python_make_bank tests/make_bank.cc)
  target_link_libraries(visa_python_make_bank PRIVATE visa::storage visa::sim visa::core)
  visa_strict(visa_python_make_bank)
  add_dependencies(visa_python visa_python_make_bank visa_gen_dataset)
endif()
