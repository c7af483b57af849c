# visa::proto_convert: core records and the bank's figures <-> visa.v1 messages (core + proto
# only), shared by the server, the C++ client library and the Python extension (position
# independent for it).
visa_library(NAME visa_proto_convert ALIAS proto_convert SOURCES
  proto_convert.cc
  audit_view.cc
  stats_convert.cc
  progress_convert.cc
  PUBLIC visa::core visa::proto)
set_target_properties(visa_proto_convert PROPERTIES POSITION_INDEPENDENT_CODE ON)

visa_test(NAME proto_convert_test
  SOURCES proto_convert_test.cc audit_view_test.cc stats_convert_test.cc progress_convert_test.cc
  LIBS visa::proto_convert visa::storage_testing)
