# visa::config: the audit service's configuration file (visa.toml): the one table of options of
# `visa serve` and `visa audit`, its TOML reader and checks. Plain values over the engine's
# limits (visa::audit) and the re-audit policy (visa::storage); no gRPC, so `visa audit` reads
# the file without linking the server.
find_package(tomlplusplus CONFIG REQUIRED)
visa_library(NAME visa_config ALIAS config SOURCES
  serve_config.cc
  PUBLIC visa::core visa::fileio visa::storage visa::audit
  PRIVATE tomlplusplus::tomlplusplus)

visa_test(NAME config_test SOURCES serve_config_test.cc LIBS visa::config LABELS unit)
if(TARGET config_test)  # the test reads docs/service.md's example file
  target_compile_definitions(config_test PRIVATE VISA_CONFIG_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
