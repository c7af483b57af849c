// Internals of storage/bank.h shared by bank.cc (open, queue, writes) and bank_reads.cc
// (reads, listing, diagnostics). Not part of the API.
//
// Locking: each shard has one writer connection, used only under `write_mu`, and a pool of
// read-only connections handed out under `read_mu` (a connection belongs to one thread while
// borrowed). A reader never takes `write_mu`, so reads never wait for writes (WAL mode).
#ifndef VISA_STORAGE_BANK_IMPL_H_
#define VISA_STORAGE_BANK_IMPL_H_

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "storage/bank.h"
#include "storage/sqlite_db.h"

namespace visa::storage {

struct ShardHandle {
  uint32_t index = 0;
  std::string path;
  std::mutex write_mu;
  std::unique_ptr<internal::Connection> writer;  // guarded by write_mu; null when read-only
  std::mutex read_mu;
  std::vector<std::unique_ptr<internal::Connection>> idle_readers;  // guarded by read_mu
};

class Bank::Impl {
 public:
  // A read-only connection borrowed from a shard's pool; returned on destruction.
  class ReadConn {
   public:
    ReadConn(ShardHandle* s, std::unique_ptr<internal::Connection> c)
        : shard_(s), conn_(std::move(c)) {}
    ReadConn(ReadConn&&) = default;
    ReadConn& operator=(ReadConn&&) = delete;
    ~ReadConn();
    internal::Connection& operator*() { return *conn_; }
    internal::Connection* operator->() { return conn_.get(); }

   private:
    ShardHandle* shard_;
    std::unique_ptr<internal::Connection> conn_;
  };

  std::string dir;
  BankOptions opts;
  uint32_t n = 0;
  std::vector<std::unique_ptr<ShardHandle>> shards;
  std::atomic<uint32_t> lease_turn{0};

  int64_t Now() const;
  Status CheckWritable() const;
  StatusOr<ReadConn> Reader(uint32_t shard) const;
  ShardHandle& ShardOfKey(std::string_view key) const;
  uint32_t ShardIndexOf(std::string_view key) const;
  // The full record of `key` through connection c; NOT_FOUND when not audited.
  static StatusOr<AuditRecord> Lookup(internal::Connection& c, std::string_view key);
};

// Page tokens of Bank::List: "v1:" + the last key returned.
std::string EncodePageToken(const std::string& last_key);
StatusOr<std::string> DecodePageToken(std::string_view token);

}  // namespace visa::storage

#endif  // VISA_STORAGE_BANK_IMPL_H_
