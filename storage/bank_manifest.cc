#include "storage/bank_manifest.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace visa::storage::internal {
namespace {

constexpr const char* kManifestFormat = "visa-audit-bank-manifest";

bool IsId(const nlohmann::json& j) {
  if (!j.is_string()) return false;
  const std::string& s = j.get_ref<const std::string&>();
  return s.size() == 32 && s.find_first_not_of("0123456789abcdef") == std::string::npos;
}

}  // namespace

Status SyncPath(const std::string& path, bool directory) {
  int fd = ::open(path.c_str(), (directory ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) return Status::Internal("cannot open " + path + ": " + std::strerror(errno));
  int rc = ::fsync(fd);
  ::close(fd);
  if (rc != 0) return Status::Internal("cannot sync " + path + ": " + std::strerror(errno));
  return Status::Ok();
}

std::string ManifestPath(const std::string& dir) { return dir + "/" + kManifestName; }

StatusOr<BankManifest> ReadManifest(const std::string& dir) {
  const std::string path = ManifestPath(dir);
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (::access(path.c_str(), F_OK) != 0) return Status::NotFound("no " + path);
    return Status::FailedPrecondition("cannot read " + path + ": " + std::strerror(errno));
  }
  std::ostringstream text;
  text << in.rdbuf();
  const auto damaged = [&path](const std::string& what) {
    return Status::DataLoss(path + " " + what +
                            ": restore it from a backup of this bank, or remove it (a writable "
                            "open writes it again when every shard records the same bank id)");
  };
  const nlohmann::json j = nlohmann::json::parse(text.str(), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || j.value("format", "") != kManifestFormat) {
    return damaged("is not a bank manifest");
  }
  if (!j.contains("version") || j["version"] != 1) {
    return damaged("has a version this program does not read (it reads 1; upgrade visa)");
  }
  BankManifest m;
  if (!IsId(j.value("bank_id", nlohmann::json()))) return damaged("holds no valid bank_id");
  m.bank_id = j["bank_id"].get<std::string>();
  const nlohmann::json shards = j.value("shards", nlohmann::json());
  const nlohmann::json count = j.value("shard_count", nlohmann::json());
  if (!shards.is_array() || !count.is_number_unsigned() || count != shards.size() ||
      shards.empty()) {
    return damaged("holds no shard list of shard_count entries");
  }
  for (size_t i = 0; i < shards.size(); ++i) {
    const nlohmann::json& s = shards[i];
    if (!s.is_object() || s.value("index", nlohmann::json()) != i ||
        !IsId(s.value("shard_id", nlohmann::json()))) {
      return damaged("has a bad entry shards[" + std::to_string(i) + "]");
    }
    m.shard_ids.push_back(s["shard_id"].get<std::string>());
  }
  return m;
}

Status WriteManifest(const std::string& dir, const BankManifest& m) {
  nlohmann::json shards = nlohmann::json::array();
  for (size_t i = 0; i < m.shard_ids.size(); ++i) {
    shards.push_back({{"index", i}, {"shard_id", m.shard_ids[i]}});
  }
  const nlohmann::json j = {{"format", kManifestFormat},
                            {"version", 1},
                            {"bank_id", m.bank_id},
                            {"shard_count", m.shard_ids.size()},
                            {"shards", shards}};
  const std::string path = ManifestPath(dir);
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << j.dump(2) << "\n";
    out.close();
    if (!out) return Status::Internal("cannot write " + tmp);
  }
  Status s = SyncPath(tmp, /*directory=*/false);
  if (s.ok() && std::rename(tmp.c_str(), path.c_str()) != 0) {
    s = Status::Internal("cannot rename " + tmp + " to " + path + ": " + std::strerror(errno));
  }
  if (!s.ok()) {
    std::remove(tmp.c_str());
    return s;
  }
  return SyncPath(dir, /*directory=*/true);
}

}  // namespace visa::storage::internal
