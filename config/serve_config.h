// The configuration file of the audit service (visa.toml): every option of `visa serve` has a
// TOML key ("tls.cert") and a flag ("--tls-cert"); a flag given on the command line overrides
// the file. `visa audit` reads the same file and takes its bank.*, vlm.*, workers.* and
// reaudit.* options (ValidateWorkConfig); it links no gRPC, so the file's table, reader and
// checks live here, below the server.
//
//   # visa.toml
//   [server]
//   listen = "127.0.0.1:50051"
//   [auth]
//   reader_tokens_file = "/etc/visa/reader.tokens"
//
//   ServeConfig c;
//   VISA_RETURN_IF_ERROR(LoadServeConfigFile("visa.toml", &c));
//
// The table of options (ServeOptions()) is the one definition the loader, the flags and
// docs/service.md follow. Errors: INVALID_ARGUMENT naming the file, line and key for a bad
// value or an unknown key; NOT_FOUND for a missing file. Thread safety: plain values.
#ifndef VISA_CONFIG_SERVE_CONFIG_H_
#define VISA_CONFIG_SERVE_CONFIG_H_

#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "audit/limits.h"
#include "core/status.h"
#include "storage/reaudit.h"

namespace visa::config {

struct ServeConfig {
  // [server]
  std::string listen = "127.0.0.1:50051";
  bool reflection = true;
  std::string log_level = "info";
  std::string port_file;   // when set, the bound port is written here once listening
  int64_t cache_mb = 256;  // audit records BatchGetAudits keeps in memory (0 = none)
  // gRPC keepalive: the server pings a connection idle this long and drops it when the ping is
  // not answered within the timeout (a vanished client's streams end); clients may ping as
  // often as every keepalive_min_client_interval_s (more often: GOAWAY too_many_pings).
  double keepalive_time_s = 60;
  double keepalive_timeout_s = 20;
  double keepalive_min_client_interval_s = 5;
  // [limits]
  audit::Limits limits;
  // [tls]
  std::string tls_cert;       // PEM certificate chain; with tls_key turns TLS on
  std::string tls_key;        // PEM private key
  std::string tls_client_ca;  // PEM CA: clients must present a certificate it signed (mTLS)
  // [auth]
  std::string reader_tokens_file;
  std::string writer_tokens_file;
  std::string admin_tokens_file;
  bool allow_unauthenticated = false;
  // [bank]
  std::string bank_dir;
  // Giving it creates the bank when the directory holds none (0 = never create: the bank must
  // exist); an existing bank must have as many.
  int64_t shards = 0;
  bool synchronous_full = false;
  bool skip_quick_check = false;  // open without PRAGMA quick_check of every shard
  bool read_only = false;         // serve queries only, never write (no vlm.endpoints)
  // [vlm]
  std::vector<std::string> endpoints;  // base URLs, e.g. "http://127.0.0.1:8000/v1"
  std::string model = "Qwen/Qwen3-VL-8B-Instruct";
  std::string api_key_env;  // name of the variable holding the API key; "" = none
  std::string api_key_file;
  int64_t max_in_flight = 64;  // per endpoint
  double connect_timeout_s = 5;
  double request_timeout_s = 120;
  int64_t max_attempts = 5;
  // An answer of 340 tokens is ~2 KB: past this many bytes the body is not read further and the
  // crop is invalid (a runaway or hostile endpoint costs no more memory or bank space).
  int64_t max_response_bytes = 64 << 10;
  bool structured_output = false;
  int64_t max_crop_pixels = 0;  // crops over this many pixels are resized before sending; 0 = off
  // [workers]
  double lease_s = 300;       // a leased crop returns to pending after this long
  double drain_s = 30;        // SIGTERM: in-flight work is finished or released within this
  int64_t lease_batch = 256;  // at most this many crops leased at once
  bool start_paused = false;
  // [reaudit]: the policy itself (storage/reaudit.h), off unless reaudit.below_reliability is
  // given (giving it turns the policy on); checked by storage::ValidateReauditPolicy.
  storage::ReauditPolicy reaudit;
};

using ServeMember =
    std::variant<std::string ServeConfig::*, int64_t ServeConfig::*, double ServeConfig::*,
                 bool ServeConfig::*, std::vector<std::string> ServeConfig::*,
                 int64_t audit::Limits::*, double storage::ReauditPolicy::*,
                 int64_t storage::ReauditPolicy::*>;

struct ServeOption {
  const char* key;  // "section.name"; the flag is the key with '.' and '_' as '-'
  ServeMember member;
  const char* help;
};

const std::vector<ServeOption>& ServeOptions();

// The field an option's member names in `c`: the config's own, its limits' or its re-audit
// policy's.
template <class T>
T& OptionField(ServeConfig& c, T ServeConfig::*m) {
  return c.*m;
}
template <class T>
T& OptionField(ServeConfig& c, T audit::Limits::*m) {
  return c.limits.*m;
}
template <class T>
T& OptionField(ServeConfig& c, T storage::ReauditPolicy::*m) {
  return c.reaudit.*m;
}
template <class M>
const auto& OptionField(const ServeConfig& c, M m) {
  return OptionField(const_cast<ServeConfig&>(c), m);
}

// Copies option `o`'s value from `from` into *to (what the file and the flags both do; giving
// reaudit.below_reliability also turns the policy on).
void CopyOption(const ServeOption& o, const ServeConfig& from, ServeConfig* to);

// "tls.client_ca" -> "tls-client-ca"; "bank.dir" -> "bank"; "reaudit.below_reliability" ->
// "reaudit-below". Every command that takes one of these settings names it so.
std::string FlagNameOf(const char* key);

// Reads a TOML file into *config (keys absent from the file keep their current values).
Status LoadServeConfigFile(const std::string& path, ServeConfig* config);
Status LoadServeConfigString(std::string_view toml, const std::string& source_name,
                             ServeConfig* config);

// Checks cross-option rules (tls_cert without tls_key, no bank, no endpoint, ...), then
// ValidateWorkConfig's.
Status ValidateServeConfig(const ServeConfig& c);
// The checks of the options `visa audit` shares with `visa serve` (bank.shards, vlm.*,
// workers.*, reaudit.* through storage::ValidateReauditPolicy): ranges a count or duration
// must hold.
Status ValidateWorkConfig(const ServeConfig& c);

}  // namespace visa::config

#endif  // VISA_CONFIG_SERVE_CONFIG_H_
