# visa::fetch: where a trainer's audits come from (a JSONL export, a bank directory opened
# read-only, a running server over gRPC) and the fetcher in front of them (LRU cache with
# expiring misses, prefetch). The I/O side of training; the losses it feeds are visa::trainer,
# which links none of this (no SQLite, no gRPC).
visa_library(NAME visa_fetch ALIAS fetch SOURCES
  audit_fetcher.cc
  jsonl_audit_source.cc
  bank_audit_source.cc
  grpc_audit_source.cc
  PUBLIC visa::core visa::trainer visa::storage visa::client Threads::Threads)

visa_test(NAME fetch_test SOURCES audit_fetcher_test.cc jsonl_audit_source_test.cc LIBS visa::fetch)
