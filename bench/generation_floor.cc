// The least CPU an audit generation run costs on this machine, part by part, with the libraries
// alone and none of the product around them (no queue, no retries, no canonicalization, no
// progress), so that bench/run prints it beside the generation rows and a target below it shows
// as out of reach rather than as code to tune:
//   1. intake: each crop file of the manifest read (fileio::ReadRegularFile) and checked as
//      `visa audit` and `visa serve` check it (audit::ValidateCropImage: the header walk and
//      libjpeg's full entropy decode, which is what catches corrupt data), and hashed twice
//      (FNV-1a: when queued, and when sent to see the file is unchanged);
//   2. HTTP: the same request bodies (vlm::BuildChatBody: base64 and JSON, the fields the
//      aiohttp baseline sends) POSTed to the simulator by libcurl alone
//      (vlm::MeasureHttpFloor: its event API, --inflight at once, each answer read and not
//      parsed);
//   3. storage: SQLite alone inserting one audit row per crop into shard files with the bank's
//      indexes, in transactions of 64 (storage::MeasureInsertFloor). A lower bound: the bank
//      writes each crop three times (queued, leased, committed).
// Prints the CPU seconds per 1,000 crops of each part (this process only) and their sum, and
// the crops/s of part 2.
//
//   ./build/bench/generation_floor --manifest crops/manifest.jsonl --request request.json
//       --url http://127.0.0.1:8000/v1 [--inflight 64] [--crops N] [--json FILE]
//
// --request is bench/print_audit_request's JSON (model, prompt, temperature, max_tokens, seed).
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "audit/limits.h"
#include "bench/cpu_time.h"
#include "bench/figures_json.h"
#include "cli/flags.h"
#include "core/record_json.h"
#include "core/shard.h"
#include "extract/manifest.h"
#include "fileio/regular_file.h"
#include "storage/sample_records.h"
#include "storage/sqlite_floor.h"
#include "vlm/chat_json.h"
#include "vlm/http_floor.h"

int main(int argc, char** argv) {
  std::string manifest, request, url, json_path;
  int64_t inflight = 64, crops = 0;
  visa::cli::FlagSet flags("generation_floor",
                           "The least CPU of audit generation, part by part, with the libraries "
                           "alone.",
                           "build/bench/generation_floor --manifest crops/manifest.jsonl "
                           "--request request.json --url http://127.0.0.1:8000/v1");
  flags.String("manifest", &manifest, "the crops (a visa extract manifest)", true);
  flags.String("request", &request, "bench/print_audit_request's JSON", true);
  flags.String("url", &url, "the simulator's base URL (http://host:port/v1)", true);
  flags.Int("inflight", &inflight, "requests at once");
  flags.Int("crops", &crops, "requests to send (default: the manifest's crops)");
  flags.String("json", &json_path, "also write the figures to this file as JSON");
  if (int rc = flags.ParseOrExit({argv + 1, argv + argc}); rc >= 0) return rc;
  if (inflight < 1) {
    std::fprintf(stderr, "generation_floor: --inflight: must be >= 1\n");
    return 2;
  }
  auto records = visa::extract::ReadManifest(manifest);
  if (!records.ok() || records->empty()) {
    std::fprintf(stderr, "generation_floor: %s: no crops\n", manifest.c_str());
    return 1;
  }
  auto request_text = visa::fileio::ReadFileToString(request);
  const nlohmann::json req =
      request_text.ok() ? nlohmann::json::parse(*request_text, nullptr, false) : nlohmann::json();
  if (!req.is_object()) {
    std::fprintf(stderr,
                 "generation_floor: --request %s: not a JSON object (write it with "
                 "bench/print_audit_request)\n",
                 request.c_str());
    return 1;
  }
  visa::vlm::ChatParams params;
  params.model = req.value("model", "");
  params.temperature = req.value("temperature", 0.0);
  params.max_tokens = req.value("max_tokens", 340);
  params.seed = req.value("seed", 0);
  const std::string prompt = req.value("prompt", "");
  const std::string dir = std::filesystem::path(manifest).parent_path().string();
  const visa::audit::Limits limits;

  // 1. intake
  std::vector<std::string> jpegs;
  visa::bench::CpuClock intake;
  uint64_t sink = 0;
  for (const visa::CropRecord& c : *records) {
    auto bytes = visa::fileio::ReadRegularFile((std::filesystem::path(dir) / c.image_path).string(),
                                               limits.max_image_bytes);
    if (!bytes.ok()) {
      std::fprintf(stderr, "generation_floor: %s\n", bytes.status().ToString().c_str());
      return 1;
    }
    if (visa::Status s = visa::audit::ValidateCropImage(*bytes, limits, "image"); !s.ok()) {
      std::fprintf(stderr, "generation_floor: %s: %s\n", c.audit_key.c_str(), s.ToString().c_str());
      return 1;
    }
    sink += visa::Fnv1a64(*bytes) + visa::Fnv1a64(*bytes);
    jpegs.push_back(std::move(bytes).value());
  }
  const double n = static_cast<double>(jpegs.size());
  const double intake_per_1000 = 1000 * intake.SelfSeconds() / n;

  // 2. HTTP
  const int total = crops > 0 ? static_cast<int>(crops) : static_cast<int>(jpegs.size());
  auto http = visa::vlm::MeasureHttpFloor(url, total, static_cast<int>(inflight), [&](int i) {
    return visa::vlm::BuildChatBody(params, jpegs[static_cast<size_t>(i) % jpegs.size()], prompt);
  });
  if (!http.ok()) {
    std::fprintf(stderr, "generation_floor: %s\n", http.status().ToString().c_str());
    return 1;
  }
  const double http_per_1000 = 1000 * http->cpu_seconds / total;

  // 3. storage
  std::vector<visa::AuditRecord> rows;
  for (size_t i = 0; i < records->size(); ++i) {
    rows.push_back(visa::storage::SampleAudit((*records)[i], static_cast<int64_t>(i)));
  }
  const std::string floor_dir = std::filesystem::temp_directory_path().string() +
                                "/visa_generation_floor_" + std::to_string(getpid());
  visa::storage::InsertFloorOptions fo;
  fo.shards = 4;
  fo.batch = 64;
  fo.indexes = visa::storage::FloorIndexes::kBank;
  auto sql = visa::storage::MeasureInsertFloor(floor_dir, rows, fo);
  std::filesystem::remove_all(floor_dir);
  if (!sql.ok()) {
    std::fprintf(stderr, "generation_floor: %s\n", sql.status().ToString().c_str());
    return 1;
  }
  const double sql_per_1000 = 1000 * sql->cpu_seconds / n;
  const double sum = intake_per_1000 + http_per_1000 + sql_per_1000;

  std::printf(
      "generation floor, %zu crops (mean %.1f KB), %d requests, %d in flight%s\n", jpegs.size(),
      [&] {
        double b = 0;
        for (const std::string& j : jpegs) b += static_cast<double>(j.size());
        return b / n / 1024;
      }(),
      total, static_cast<int>(inflight), sink == 42 ? " " : "");
  std::printf("  intake (read, image check, 2 hashes): %.3f CPU s per 1,000 crops\n",
              intake_per_1000);
  std::printf("  HTTP (libcurl, body built):           %.3f CPU s per 1,000 crops, %.0f crops/s\n",
              http_per_1000, total / http->wall_seconds);
  std::printf("  storage (SQLite, one row per crop):   %.3f CPU s per 1,000 crops\n", sql_per_1000);
  std::printf("  sum:                                  %.3f CPU s per 1,000 crops\n", sum);
  visa::bench::Figures f("generation_floor");
  f.Add("intake CPU s per 1,000 crops", intake_per_1000, "s");
  f.Add("HTTP CPU s per 1,000 crops", http_per_1000, "s");
  f.Add("HTTP crops/s", total / http->wall_seconds, "crops/s");
  f.Add("storage CPU s per 1,000 crops", sql_per_1000, "s");
  f.Add("floor CPU s per 1,000 crops", sum, "s");
  f.Param("crops", static_cast<int64_t>(jpegs.size()));
  f.Param("requests", static_cast<int64_t>(total));
  f.Param("inflight", static_cast<int64_t>(inflight));
  if (!json_path.empty() && !f.Write(json_path)) return 1;
  return 0;
}
