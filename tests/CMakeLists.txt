# End-to-end tests and the tests' tooling (tooling/: process runner, hostile images, ...).
add_subdirectory(tooling)

# The include root of the end-to-end tests' own headers ("tests/service_harness.h", ...).
add_library(visa_tests_root INTERFACE)
visa_include_root(visa_tests_root INTERFACE)

if(VISA_FUZZ)
  add_subdirectory(fuzz)
endif()

if(NOT VISA_BUILD_TESTS)
  return()
endif()

# The seed corpora of the fuzz targets (tests/fuzz/make_fuzz_seeds.cc), rerun by hand when a
# format changes; not a test.
add_executable(make_fuzz_seeds fuzz/make_fuzz_seeds.cc)
target_link_libraries(make_fuzz_seeds PRIVATE visa::testing visa::sim visa::trainer
                      visa::server visa::storage_testing)
visa_strict(make_fuzz_seeds)

# tools/tsan_reports.py decides which ThreadSanitizer reports fail CI (deploy/run-tests.sh).
find_program(VISA_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(VISA_PYTHON3)
  add_test(NAME tsan_reports_test
           COMMAND ${VISA_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/tsan_reports_test.py)
  set_tests_properties(tsan_reports_test PROPERTIES LABELS unit TIMEOUT 60)
  # The repository stands on its own: no tracked file points outside it (tests/repo_lint_test.py).
  add_test(NAME repo_lint_test COMMAND ${VISA_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/repo_lint_test.py)
  set_tests_properties(repo_lint_test PROPERTIES LABELS unit TIMEOUT 60
                       ENVIRONMENT "VISA_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  # Every mutant of tools/mutants.json still finds its text once in its file (no build).
  add_test(NAME mutants_check_test
           COMMAND ${VISA_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/mutate.py --check)
  set_tests_properties(mutants_check_test PROPERTIES LABELS unit TIMEOUT 60)
  # The link closure check of cmake/VisaLinkCheck.cmake (the maths target links no gRPC or
  # SQLite, checked at every configure) finds planted chains and passes a clean closure.
  add_test(NAME link_check_test
           COMMAND ${CMAKE_COMMAND} -S ${PROJECT_SOURCE_DIR}/cmake/link_check_test
                   -B ${CMAKE_CURRENT_BINARY_DIR}/link_check_test)
  set_tests_properties(link_check_test PROPERTIES LABELS unit TIMEOUT 60)
  # The layer order and the include invariants of ARCHITECTURE.md (tests/layering_test.py);
  # --self-test: planted back-edges, a cycle and an I/O include in core are each reported.
  add_test(NAME layering_test
           COMMAND ${VISA_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/layering_test.py --self-test)
  set_tests_properties(layering_test PROPERTIES LABELS unit TIMEOUT 60
                       ENVIRONMENT "VISA_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  # The Kubernetes manifests as an API server would take them, offline: the OpenAPI schema and
  # the cross-field rules (tools/k8s_check); --self-test: each rule's broken fixture must fail.
  find_program(VISA_NODE node)
  if(VISA_NODE)
    add_test(NAME k8s_manifest_test
             COMMAND ${VISA_NODE} ${PROJECT_SOURCE_DIR}/tools/k8s_check/check.js
                     --self-test ${PROJECT_SOURCE_DIR}/tools/k8s_check/fixtures
                     --docs ${PROJECT_SOURCE_DIR}/docs/distributed.md
                     ${PROJECT_SOURCE_DIR}/deploy/k8s)
    set_tests_properties(k8s_manifest_test PROPERTIES LABELS unit TIMEOUT 60)
  else()
    message(STATUS "node not found: k8s_manifest_test left out (deploy/setup.sh installs it)")
  endif()
  # In the tsan tree, the gate on real TSan logs: a racy probe must fail it, a locked one not.
  if(VISA_TSAN)
    add_executable(tsan_gate_probe tsan_gate_probe.cc)
    visa_strict(tsan_gate_probe)
    target_link_libraries(tsan_gate_probe PRIVATE Threads::Threads)
    add_dependencies(visa_tsan_tests tsan_gate_probe)
    add_test(NAME tsan_gate_live_test
             COMMAND ${VISA_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/tsan_reports_test.py LiveTest)
    set_tests_properties(tsan_gate_live_test PROPERTIES LABELS threads TIMEOUT 120
      ENVIRONMENT "VISA_TSAN_PROBE=$<TARGET_FILE:tsan_gate_probe>;VISA_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endif()
endif()

visa_test(NAME cli_e2e_test SOURCES cli_e2e_test.cc LIBS visa::testing LABELS e2e)
target_compile_definitions(cli_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(cli_e2e_test visa)

visa_test(NAME inspect_e2e_test SOURCES inspect_e2e_test.cc
  LIBS visa::testing visa::storage visa::storage_testing ${OpenCV_LIBS} LABELS e2e)
target_compile_definitions(inspect_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(inspect_e2e_test visa)
# The gallery is looked at in a real browser: headless Chromium (deploy/setup.sh installs it;
# without it the test fails saying so, it does not skip).
find_program(VISA_CHROMIUM NAMES chromium chromium-browser)
if(NOT VISA_CHROMIUM)
  set(VISA_CHROMIUM /usr/bin/chromium)
endif()
target_compile_definitions(inspect_e2e_test PRIVATE VISA_CHROMIUM="${VISA_CHROMIUM}")

visa_test(NAME trainer_cli_e2e_test SOURCES trainer_cli_e2e_test.cc
  LIBS visa::testing visa::trainer LABELS e2e)
target_compile_definitions(trainer_cli_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(trainer_cli_e2e_test visa)

visa_test(NAME eval_e2e_test SOURCES eval_e2e_test.cc eval_forecast_e2e_test.cc
  LIBS visa::testing visa::sim ${OpenCV_LIBS} LABELS e2e TIMEOUT 300)
target_compile_definitions(eval_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
  GEN_BIN="$<TARGET_FILE:visa_gen_dataset>")
add_dependencies(eval_e2e_test visa visa_gen_dataset)

visa_test(NAME canonicalize_e2e_test SOURCES canonicalize_e2e_test.cc LIBS visa::testing
  nlohmann_json::nlohmann_json LABELS e2e)
target_compile_definitions(canonicalize_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(canonicalize_e2e_test visa)

# The VLM client against the simulator process over loopback HTTP.
visa_test(NAME vlm_client_e2e_test SOURCES vlm_client_e2e_test.cc
          LIBS visa::vlm visa::sim visa::testing LABELS e2e server)
target_compile_definitions(vlm_client_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(vlm_client_e2e_test visa_vlm_sim_bin)

# The audit bank under real processes (storage): a child writer SIGKILLed at random
# moments, and reader processes beside a writer.
add_executable(bank_child bank_child.cc)
target_link_libraries(bank_child PRIVATE visa::storage visa::storage_testing visa::cli
                      visa_tests_root)
visa_strict(bank_child)
visa_test(NAME bank_crash_test SOURCES bank_crash_test.cc
  LIBS visa::testing visa::storage visa::storage_testing visa_tests_root LABELS e2e TIMEOUT 300)
target_compile_definitions(bank_crash_test PRIVATE VISA_BANK_CHILD="$<TARGET_FILE:bank_child>")
add_dependencies(bank_crash_test bank_child)

visa_test(NAME bank_cli_e2e_test SOURCES bank_cli_e2e_test.cc
  LIBS visa::testing visa::storage visa::storage_testing LABELS e2e)
target_compile_definitions(bank_cli_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(bank_cli_e2e_test visa)

# The audit service end to end: a real `visa serve` process, real clients over loopback gRPC.
add_library(visa_service_harness STATIC service_harness.cc)
target_link_libraries(visa_service_harness PUBLIC visa_tests_root visa::client visa::testing
                      visa::sim visa::storage visa::storage_testing visa::server GTest::gtest
                      OpenCV::imgcodecs)
target_compile_definitions(visa_service_harness PUBLIC VISA_BIN="$<TARGET_FILE:visa>")
visa_strict(visa_service_harness)

# The bank attacked from outside (emptied, foreign, corrupt or read-only shards, a deleted lock
# file, a full disk) under real processes; mounts a tmpfs and a read-only bind mount where
# permitted (skipped otherwise).
visa_test(NAME storage_e2e_test SOURCES storage_e2e_test.cc
  LIBS visa_service_harness visa::testing visa::audit visa::storage visa::storage_testing
  LABELS e2e server TIMEOUT 300)
target_compile_definitions(storage_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(storage_e2e_test visa visa_vlm_sim_bin)

visa_test(NAME service_query_e2e_test SOURCES service_query_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server)
target_compile_definitions(service_query_e2e_test PRIVATE
                           VISA_SERVICE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(service_query_e2e_test visa)

# What one client's open streams may cost the others: submit slots per token, idle submit
# streams closed, a paused stream's crops queued, keepalive pings accepted; watchers per token.
visa_test(NAME stream_limits_e2e_test SOURCES stream_limits_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 180)
add_dependencies(stream_limits_e2e_test visa)

# SubmitCrops' replace: the rejection's advice, the admin role, a mixed stream, and a replace
# racing the lease of the old image (the simulator holds its request).
visa_test(NAME submit_replace_e2e_test SOURCES submit_replace_e2e_test.cc
          LIBS visa_service_harness visa::testing LABELS e2e server)
target_compile_definitions(submit_replace_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(submit_replace_e2e_test visa visa_vlm_sim_bin)

# The `buf curl` commands of docs/service.md, run as written against a real `visa serve`.
visa_test(NAME buf_curl_e2e_test SOURCES buf_curl_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server)
target_compile_definitions(buf_curl_e2e_test PRIVATE
                           VISA_SERVICE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(buf_curl_e2e_test visa)


visa_test(NAME service_pipeline_e2e_test SOURCES service_pipeline_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 300)
target_compile_definitions(service_pipeline_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(service_pipeline_e2e_test visa visa_vlm_sim_bin)

# The errors a user meets first, through the real binary: cause and next step in each.
visa_test(NAME errors_e2e_test SOURCES errors_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 180)
target_compile_definitions(errors_e2e_test PRIVATE VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(errors_e2e_test visa visa_vlm_sim_bin)

# --json on version, progress, submit, audit and check, through the real binary.
visa_test(NAME json_output_e2e_test SOURCES json_output_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 180)
target_compile_definitions(json_output_e2e_test PRIVATE VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(json_output_e2e_test visa visa_vlm_sim_bin)

visa_test(NAME audit_e2e_test SOURCES audit_e2e_test.cc
  LIBS visa::testing visa::sim visa::extract visa::storage LABELS e2e server TIMEOUT 300)
target_compile_definitions(audit_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(audit_e2e_test visa visa_vlm_sim_bin)

visa_test(NAME compare_e2e_test SOURCES compare_e2e_test.cc
  LIBS visa::testing visa::sim ${OpenCV_LIBS} LABELS e2e TIMEOUT 300)
target_compile_definitions(compare_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(compare_e2e_test visa visa_vlm_sim_bin)

# deploy/publish-bank.sh, the cluster recipes' step from node-local disk to shared storage.
add_test(NAME publish_bank_test
         COMMAND bash ${PROJECT_SOURCE_DIR}/tests/publish_bank_test.sh $<TARGET_FILE:visa>)
set_tests_properties(publish_bank_test PROPERTIES LABELS e2e TIMEOUT 60)

visa_test(NAME slurm_e2e_test SOURCES slurm_e2e_test.cc
  LIBS visa::testing visa::sim LABELS e2e TIMEOUT 300)
target_compile_definitions(slurm_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>"
                           VISA_SOURCE="${PROJECT_SOURCE_DIR}")
add_dependencies(slurm_e2e_test visa visa_vlm_sim_bin)

visa_test(NAME trainer_grpc_e2e_test SOURCES trainer_grpc_e2e_test.cc
  LIBS visa_service_harness visa::fetch visa::trainer visa::storage LABELS e2e)
add_dependencies(trainer_grpc_e2e_test visa)

visa_test(NAME extract_e2e_test SOURCES extract_e2e_test.cc
  LIBS visa::testing visa::extract visa::sim
  LABELS e2e TIMEOUT 300)
target_compile_definitions(extract_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
  GEN_BIN="$<TARGET_FILE:visa_gen_dataset>")
add_dependencies(extract_e2e_test visa visa_gen_dataset)

visa_test(NAME track_e2e_test SOURCES track_e2e_test.cc
  LIBS visa::testing visa_service_harness visa::tracks visa::extract nlohmann_json::nlohmann_json
  LABELS e2e TIMEOUT 300)
target_compile_definitions(track_e2e_test PRIVATE GEN_BIN="$<TARGET_FILE:visa_gen_dataset>"
  VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(track_e2e_test visa visa_gen_dataset visa_vlm_sim_bin)

visa_test(NAME demo_e2e_test SOURCES demo_e2e_test.cc
  LIBS visa::testing visa::core ${OpenCV_LIBS} LABELS e2e TIMEOUT 1500)
target_compile_definitions(demo_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>")
add_dependencies(demo_e2e_test visa visa_vlm_sim_bin visa_gen_dataset visa_noisy_detections
  visa_train_demo)

# Security with real processes: TLS / mutual TLS (openssl-made certificates), limits, input
# paths, secrets in logs, the default bind.
visa_test(NAME security_e2e_test SOURCES security_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 180)
target_compile_definitions(security_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(security_e2e_test visa visa_vlm_sim_bin)

# Hostile images and files from outside: scan bombs beside readers, JPEGs that do not cover
# their header, PNG crops end to end, files `visa submit` must not read.
visa_test(NAME intake_e2e_test SOURCES intake_e2e_test.cc
          LIBS visa_service_harness ${OpenCV_LIBS} LABELS e2e server TIMEOUT 300)
target_compile_definitions(intake_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(intake_e2e_test visa visa_vlm_sim_bin)

# The fault campaign (every simulator fault at once, 10 SIGKILLs of `visa serve`) and
# the trainer-side load beside a running generation.
visa_test(NAME fault_campaign_e2e_test SOURCES fault_campaign_e2e_test.cc
          LIBS visa_service_harness visa::extract LABELS e2e server TIMEOUT 400)
target_compile_definitions(fault_campaign_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>"
                           GEN_BIN="$<TARGET_FILE:visa_gen_dataset>")
add_dependencies(fault_campaign_e2e_test visa visa_vlm_sim_bin visa_gen_dataset)

# Re-audits from the next-best view: `visa audit` and `visa serve` (SIGKILLed mid-run) with the
# re-audit policy against the simulator.
visa_test(NAME reaudit_e2e_test SOURCES reaudit_e2e_test.cc
          LIBS visa_service_harness LABELS e2e server TIMEOUT 400)
target_compile_definitions(reaudit_e2e_test PRIVATE VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
add_dependencies(reaudit_e2e_test visa visa_vlm_sim_bin)

add_executable(visa_service_load service_load.cc)
target_link_libraries(visa_service_load PRIVATE visa_service_harness visa::cli)
target_compile_definitions(visa_service_load PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>")
visa_strict(visa_service_load)
add_dependencies(visa_service_load visa visa_vlm_sim_bin)
# 60 s by default on demand (the load figure of docs/reliability.md, section 8); 5 s in ctest,
# where it asserts no errors.
add_test(NAME service_load_e2e_test COMMAND visa_service_load --duration-s 5)
set_tests_properties(service_load_e2e_test PROPERTIES LABELS e2e TIMEOUT 120)

# `visa extract` (--priority rare-first, --views K) into `visa audit` and `visa submit`.
visa_test(NAME extract_audit_e2e_test SOURCES extract_audit_e2e_test.cc
          LIBS visa_service_harness visa::extract LABELS e2e server TIMEOUT 300)
target_compile_definitions(extract_audit_e2e_test PRIVATE
                           VISA_SIM_BIN="$<TARGET_FILE:visa_vlm_sim_bin>"
                           GEN_BIN="$<TARGET_FILE:visa_gen_dataset>")
add_dependencies(extract_audit_e2e_test visa visa_vlm_sim_bin visa_gen_dataset)

# One name per setting: every old flag name, "did you mean", audit's and serve's shared options,
# and the flags of every `visa` command in README.md and docs/.
visa_test(NAME flag_names_e2e_test SOURCES flag_names_e2e_test.cc LIBS visa::testing visa::cli
          LABELS e2e)
target_compile_definitions(flag_names_e2e_test PRIVATE VISA_BIN="$<TARGET_FILE:visa>"
                           VISA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(flag_names_e2e_test visa)
