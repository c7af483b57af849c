# The self-test of cmake/VisaLinkCheck.cmake (ctest's link_check_test): planted link chains of
# the shapes the project uses (a static library's PRIVATE dependency, an alias, an imported
# target's own interface) must each be found, and a clean closure must not be. Configuring this
# project fails unless every case holds.
cmake_minimum_required(VERSION 3.25)
project(visa_link_check_test LANGUAGES C)
include(${CMAKE_CURRENT_LIST_DIR}/../VisaLinkCheck.cmake)

file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/empty.c "int visa_link_check_empty(void) { return 0; }\n")
set(src ${CMAKE_CURRENT_BINARY_DIR}/empty.c)
add_library(SQLite::SQLite3 INTERFACE IMPORTED)
add_library(protobuf::libprotobuf INTERFACE IMPORTED)
add_library(gRPC::grpc++ INTERFACE IMPORTED)
set_target_properties(gRPC::grpc++ PROPERTIES INTERFACE_LINK_LIBRARIES protobuf::libprotobuf)
add_library(core STATIC ${src})

# A maths library whose PRIVATE storage dependency links SQLite.
add_library(storage STATIC ${src})
target_link_libraries(storage PUBLIC core PRIVATE SQLite::SQLite3)
add_library(maths_private STATIC ${src})
target_link_libraries(maths_private PRIVATE storage)
# Through an alias and an imported target's own interface (gRPC -> protobuf).
add_library(client STATIC ${src})
target_link_libraries(client PUBLIC gRPC::grpc++)
add_library(visa::client ALIAS client)
add_library(maths_alias STATIC ${src})
target_link_libraries(maths_alias PUBLIC core visa::client)
# Clean: the maths above the storage library, which is fine the other way round.
add_library(maths_clean STATIC ${src})
target_link_libraries(maths_clean PUBLIC core)
add_library(fetch STATIC ${src})
target_link_libraries(fetch PUBLIC maths_clean storage visa::client)
# The audit command's library: the engine and the config are fine; the server (reached through
# a PRIVATE dependency of a helper) is not, nor gRPC under it.
add_library(visa_server STATIC ${src})
target_link_libraries(visa_server PUBLIC core gRPC::grpc++)
add_library(visa::server ALIAS visa_server)
add_library(engine STATIC ${src})
target_link_libraries(engine PUBLIC storage)
add_library(app_audit_clean STATIC ${src})
target_link_libraries(app_audit_clean PUBLIC engine core)
add_library(serve_helper STATIC ${src})
target_link_libraries(serve_helper PRIVATE visa::server)
add_library(app_audit_server STATIC ${src})
target_link_libraries(app_audit_server PUBLIC engine serve_helper)
add_library(app_audit_grpc STATIC ${src})
target_link_libraries(app_audit_grpc PRIVATE engine gRPC::grpc++)

set(failures)
foreach(case "maths_private;sqlite;maths_private -> storage -> SQLite::SQLite3"
             "maths_alias;protobuf;maths_alias -> visa::client -> client -> gRPC::grpc++ -> protobuf::libprotobuf"
             "maths_clean;sqlite|grpc|protobuf|^storage$|^client$;"
             "fetch;sqlite;fetch -> storage -> SQLite::SQLite3"
             "app_audit_clean;grpc|^visa_(server|client|proto|proto_convert|fetch)$;"
             "app_audit_server;grpc|^visa_(server|client|proto|proto_convert|fetch)$;app_audit_server -> serve_helper -> visa::server -> visa_server"
             "app_audit_grpc;grpc|^visa_(server|client|proto|proto_convert|fetch)$;app_audit_grpc -> gRPC::grpc++")
  list(GET case 0 target)
  list(GET case 1 forbid)
  list(GET case 2 want)
  visa_link_closure_violation(TARGET ${target} FORBID "${forbid}" OUT got)
  if(NOT got STREQUAL want)
    list(APPEND failures "${target} (forbid ${forbid}): found '${got}', expected '${want}'")
  endif()
endforeach()
if(failures)
  list(JOIN failures "\n  " text)
  message(FATAL_ERROR "the link check missed a planted chain or reported a clean one:\n  ${text}")
endif()
message(STATUS "link check self-test: every planted chain found, the clean closure clean")
