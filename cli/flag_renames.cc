#include "cli/flag_renames.h"

namespace visa::cli {

const std::vector<FlagRename>& FlagRenames() {
  static const std::vector<FlagRename> kRenames = {
      {"visa audit", "vlm", "vlm-endpoints"},
      {"visa audit", "model", "vlm-model"},
      {"visa audit", "inflight", "vlm-max-in-flight"},
      {"visa audit", "timeout-s", "vlm-request-timeout-s"},
      {"visa audit", "max-attempts", "vlm-max-attempts"},
      {"visa audit", "api-key-env", "vlm-api-key-env"},
      {"visa audit", "api-key-file", "vlm-api-key-file"},
      {"visa audit", "structured-output", "vlm-structured-output"},
      {"visa audit", "max-crop-pixels", "vlm-max-crop-pixels"},
      {"visa audit", "sync-full", "bank-synchronous-full"},
      {"visa audit", "lease-s", "workers-lease-s"},
      {"visa serve", "bank-dir", "bank"},
      {"visa import", "shards", "bank-shards"},
      {"visa merge", "shards", "bank-shards"},
      {"visa submit", "max-image-bytes", "limits-max-image-bytes"},
      {"visa loss", "input", "in"},
      {"visa loss", "output", "out"},
  };
  return kRenames;
}

}  // namespace visa::cli
