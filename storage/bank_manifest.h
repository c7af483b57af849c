// The bank manifest: `bank-manifest.json` in the bank directory, written once when the bank is
// created (staged and linked with its shards), recording the bank's identity: its bank id, its
// shard count and each shard's own id. Every open judges every shard against it (bank_open.cc):
// a shard whose bank id or shard id is not the manifest's belongs to another bank, however many
// shards agree with it. docs/storage.md ("The bank manifest") gives the format.
//
//   {"format": "visa-audit-bank-manifest", "version": 1, "bank_id": "<32 hex>",
//    "shard_count": 2, "shards": [{"index": 0, "shard_id": "<32 hex>"}, ...]}
//
// A bank made before manifests has none: a writable open writes it when every shard records the
// same bank id; a read-only open reads such a bank as before, and refuses one whose shards
// disagree (there is nothing to tell which bank is this one).
//
// Errors: ReadManifest is NOT_FOUND when there is no manifest, DATA_LOSS naming the file when it
// does not parse or contradicts itself; WriteManifest INTERNAL naming the file.
// Thread safety: plain functions over files. Internal to storage/.
#ifndef VISA_STORAGE_BANK_MANIFEST_H_
#define VISA_STORAGE_BANK_MANIFEST_H_

#include <cstdint>
#include <string>
#include <vector>

#include "core/status.h"

namespace visa::storage::internal {

inline constexpr const char* kManifestName = "bank-manifest.json";

struct BankManifest {
  std::string bank_id;
  std::vector<std::string> shard_ids;  // [i]: shard i's id; size() is the shard count
};

// "<dir>/bank-manifest.json".
std::string ManifestPath(const std::string& dir);
StatusOr<BankManifest> ReadManifest(const std::string& dir);
// Writes the manifest of `dir` whole: a temporary file, synced, renamed into place, and the
// directory synced. Replaces an existing one.
Status WriteManifest(const std::string& dir, const BankManifest& m);
// fsync of a file, or of a directory (its entries), naming it on error.
Status SyncPath(const std::string& path, bool directory);

}  // namespace visa::storage::internal

#endif  // VISA_STORAGE_BANK_MANIFEST_H_
