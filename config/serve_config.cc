#include "config/serve_config.h"

#include <toml++/toml.h>

#include <limits>
#include <set>
#include <sstream>
#include <utility>

#include "core/checked_number.h"
#include "core/record_limits.h"
#include "core/suggest.h"
#include "core/view_key.h"
#include "fileio/regular_file.h"

namespace visa::config {

const std::vector<ServeOption>& ServeOptions() {
  static const std::string kMaxViewsHelp =
      "views per instance the re-audit policy may audit, view 0 included ([1, " +
      std::to_string(kMaxViews) + "])";
  static const std::vector<ServeOption> kOptions = {
      {"server.listen", &ServeConfig::listen, "address:port to listen on (loopback by default)"},
      {"server.reflection", &ServeConfig::reflection, "serve gRPC server reflection"},
      {"server.log_level", &ServeConfig::log_level, "debug, info, warn or error"},
      {"server.port_file", &ServeConfig::port_file,
       "write the bound port to this file once listening (for listen = \"127.0.0.1:0\")"},
      {"server.cache_mb", &ServeConfig::cache_mb,
       "MiB of serialized audits BatchGetAudits keeps in memory (0 = read the bank every call)"},
      {"server.keepalive_time_s", &ServeConfig::keepalive_time_s,
       "seconds a connection may be silent before the server pings it (keepalive)"},
      {"server.keepalive_timeout_s", &ServeConfig::keepalive_timeout_s,
       "seconds the server waits for the answer to its ping before dropping the connection "
       "(its streams end, their slots are free)"},
      {"server.keepalive_min_client_interval_s", &ServeConfig::keepalive_min_client_interval_s,
       "shortest interval between a client's keepalive pings that the server accepts"},
      {"limits.max_message_bytes", &audit::Limits::max_message_bytes,
       "largest gRPC message, bytes"},
      {"limits.max_image_bytes", &audit::Limits::max_image_bytes, "largest crop image, bytes"},
      {"limits.max_image_pixels", &audit::Limits::max_image_pixels, "largest crop image, pixels"},
      {"limits.max_jpeg_scans", &audit::Limits::max_jpeg_scans,
       "most scans in one JPEG crop (a progressive JPEG has about 10)"},
      {"limits.image_check_threads", &audit::Limits::image_check_threads,
       "threads that decode submitted images, apart from the query path's"},
      {"limits.max_batch_keys", &audit::Limits::max_batch_keys, "most keys in one BatchGetAudits"},
      {"limits.max_page_size", &audit::Limits::max_page_size,
       "most records in one ListAudits page"},
      {"limits.max_submit_streams", &audit::Limits::max_submit_streams,
       "SubmitCrops streams open at once (one more is RESOURCE_EXHAUSTED; admins' streams "
       "are not counted here)"},
      {"limits.max_submit_streams_per_token", &audit::Limits::max_submit_streams_per_token,
       "SubmitCrops streams one token may hold open (within max_submit_streams)"},
      {"limits.submit_idle_timeout_s", &audit::Limits::submit_idle_timeout_s,
       "seconds a SubmitCrops stream may send nothing before it is closed (DEADLINE_EXCEEDED)"},
      {"limits.max_watchers_per_token", &audit::Limits::max_watchers_per_token,
       "WatchProgress streams one token may hold open (one more is RESOURCE_EXHAUSTED)"},
      {"limits.max_stream_buffer_bytes", &audit::Limits::max_stream_buffer_bytes,
       "bytes of crops one SubmitCrops stream holds before queuing them (>= max_image_bytes)"},
      {"tls.cert", &ServeConfig::tls_cert, "PEM certificate chain (TLS on with tls.key)"},
      {"tls.key", &ServeConfig::tls_key, "PEM private key"},
      {"tls.client_ca", &ServeConfig::tls_client_ca,
       "PEM CA; when set, clients must present a certificate signed by it (mutual TLS)"},
      {"auth.reader_tokens_file", &ServeConfig::reader_tokens_file,
       "file of reader tokens, one per line"},
      {"auth.writer_tokens_file", &ServeConfig::writer_tokens_file,
       "file of writer tokens, one per line"},
      {"auth.admin_tokens_file", &ServeConfig::admin_tokens_file,
       "file of admin tokens, one per line"},
      {"auth.allow_unauthenticated", &ServeConfig::allow_unauthenticated,
       "every caller is admin without a token (local sandbox only)"},
      {"bank.dir", &ServeConfig::bank_dir, "audit bank directory"},
      {"bank.shards", &ServeConfig::shards,
       "create the bank with this many shards when the directory holds none (0 = the bank must "
       "exist); an existing bank must have as many"},
      {"bank.skip_quick_check", &ServeConfig::skip_quick_check,
       "open without the quick_check of every shard (faster start of a large bank; a damaged "
       "page then fails only the calls that read it)"},
      {"bank.read_only", &ServeConfig::read_only,
       "open the bank read-only (a read-only mount or files): queries only, no vlm.endpoints, "
       "submissions refused"},
      {"bank.synchronous_full", &ServeConfig::synchronous_full,
       "fsync every commit (survives power loss; default survives a process crash)"},
      {"vlm.endpoints", &ServeConfig::endpoints,
       "OpenAI-compatible base URLs (TOML array; flag: comma-separated)"},
      {"vlm.model", &ServeConfig::model, "model name the endpoints serve"},
      {"vlm.api_key_env", &ServeConfig::api_key_env, "environment variable holding the API key"},
      {"vlm.api_key_file", &ServeConfig::api_key_file, "file holding the API key"},
      {"vlm.max_in_flight", &ServeConfig::max_in_flight, "requests in flight per endpoint"},
      {"vlm.connect_timeout_s", &ServeConfig::connect_timeout_s, "connect timeout, seconds"},
      {"vlm.request_timeout_s", &ServeConfig::request_timeout_s, "request timeout, seconds"},
      {"vlm.max_attempts", &ServeConfig::max_attempts, "attempts per crop before it fails"},
      {"vlm.max_response_bytes", &ServeConfig::max_response_bytes,
       "largest answer body read from an endpoint; a longer answer is cut there and the crop "
       "is invalid"},
      {"vlm.structured_output", &ServeConfig::structured_output,
       "send the answer's JSON schema as response_format"},
      {"vlm.max_crop_pixels", &ServeConfig::max_crop_pixels,
       "resize a crop with more pixels than this (same aspect ratio) before sending it; the "
       "bank keeps the original (0 = off)"},
      {"workers.lease_s", &ServeConfig::lease_s,
       "seconds before a leased crop goes back to pending"},
      {"workers.drain_s", &ServeConfig::drain_s,
       "seconds SIGTERM waits for in-flight work before releasing it"},
      {"workers.lease_batch", &ServeConfig::lease_batch, "most crops leased at once"},
      {"workers.start_paused", &ServeConfig::start_paused, "start with the workers paused"},
      {"reaudit.below_reliability", &storage::ReauditPolicy::below_reliability,
       "re-audit policy on: an instance whose audits are invalid, failed or below this "
       "reliability ([0, 1]) is audited again from its next view (off when not given)"},
      {"reaudit.max_views", &storage::ReauditPolicy::max_views, kMaxViewsHelp.c_str()},
  };
  return kOptions;
}

void CopyOption(const ServeOption& o, const ServeConfig& from, ServeConfig* to) {
  std::visit(
      [&](auto member) {
        OptionField(*to, member) = OptionField(from, member);
        if constexpr (std::is_same_v<decltype(member), double storage::ReauditPolicy::*>) {
          to->reaudit.enabled = true;  // the policy is on once its reliability is given
        }
      },
      o.member);
}

std::string FlagNameOf(const char* key) {
  // The two flags shorter than their key: the bank is --bank in every command, and the policy
  // is named as `visa audit` always named it.
  if (std::string_view(key) == "bank.dir") return "bank";
  if (std::string_view(key) == "reaudit.below_reliability") return "reaudit-below";
  std::string s = key;
  for (char& c : s) {
    if (c == '.' || c == '_') c = '-';
  }
  return s;
}

namespace {

std::string Where(const std::string& source, const toml::node& n, const std::string& key) {
  std::ostringstream o;
  o << source << ":" << n.source().begin.line << ": " << key;
  return o.str();
}

// Parses `n` as option `opt`'s kind into *value (a scratch config; CopyOption applies it).
Status ParseNode(const ServeOption& opt, const toml::node& n, const std::string& where,
                 ServeConfig* value) {
  auto bad = [&](const char* want) {
    return Status::InvalidArgument(where + ": expected " + std::string(want));
  };
  return std::visit(
      [&](auto member) -> Status {
        auto& field = OptionField(*value, member);
        using T = std::decay_t<decltype(field)>;
        if constexpr (std::is_same_v<T, std::string>) {
          auto v = n.value<std::string>();
          if (!n.is_string() || !v) return bad("a string");
          field = *v;
        } else if constexpr (std::is_same_v<T, int64_t>) {
          if (!n.is_integer()) return bad("an integer");
          int64_t v = *n.value<int64_t>();
          if (v < 0) return bad("a non-negative integer");
          field = v;
        } else if constexpr (std::is_same_v<T, double>) {
          if (!n.is_number()) return bad("a number");
          double v = *n.value<double>();
          if (!(v >= 0)) return bad("a non-negative number");
          field = v;
        } else if constexpr (std::is_same_v<T, bool>) {
          if (!n.is_boolean()) return bad("true or false");
          field = *n.value<bool>();
        } else {
          const toml::array* arr = n.as_array();
          if (arr == nullptr) return bad("an array of strings");
          std::vector<std::string> out;
          for (const toml::node& e : *arr) {
            if (!e.is_string()) return bad("an array of strings");
            out.push_back(*e.value<std::string>());
          }
          field = std::move(out);
        }
        return Status::Ok();
      },
      opt.member);
}

}  // namespace

Status LoadServeConfigString(std::string_view text, const std::string& source,
                             ServeConfig* config) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream o;
    o << source << ":" << e.source().begin.line << ": " << e.description();
    return Status::InvalidArgument(o.str());
  }
  std::set<std::string> known;
  for (const ServeOption& o : ServeOptions()) known.insert(o.key);
  ServeConfig c = *config;
  for (const auto& [section_key, section_node] : root) {
    std::string section(section_key.str());
    const toml::table* section_table = section_node.as_table();
    if (section_table == nullptr) {
      return Status::InvalidArgument(Where(source, section_node, section) +
                                     ": expected a [section] table");
    }
    for (const auto& [k, n] : *section_table) {
      std::string key = section + "." + std::string(k.str());
      if (known.count(key) == 0) {
        return Status::InvalidArgument(
            Where(source, n, key) + ": unknown option" +
            DidYouMean(key, std::vector<std::string>(known.begin(), known.end())) +
            " (see docs/service.md)");
      }
      for (const ServeOption& o : ServeOptions()) {
        if (key != o.key) continue;
        ServeConfig value;
        VISA_RETURN_IF_ERROR(ParseNode(o, n, Where(source, n, key), &value));
        CopyOption(o, value, &c);
      }
    }
  }
  *config = std::move(c);
  return Status::Ok();
}

Status LoadServeConfigFile(const std::string& path, ServeConfig* config) {
  StatusOr<std::string> text = fileio::ReadFileToString(path);
  if (!text.ok()) return Status::NotFound("config file: cannot read " + path);
  return LoadServeConfigString(*text, path, config);
}

Status ValidateServeConfig(const ServeConfig& c) {
  if (c.tls_cert.empty() != c.tls_key.empty()) {
    return Status::InvalidArgument("tls.cert and tls.key: give both or neither");
  }
  if (!c.tls_client_ca.empty() && c.tls_cert.empty()) {
    return Status::InvalidArgument("tls.client_ca: needs tls.cert and tls.key");
  }
  if (c.bank_dir.empty()) return Status::InvalidArgument("bank.dir: required");
  if (c.read_only && !c.endpoints.empty()) {
    return Status::InvalidArgument(
        "bank.read_only: a read-only server audits nothing; drop "
        "vlm.endpoints");
  }
  if (c.listen.find(':') == std::string::npos) {
    return Status::InvalidArgument("server.listen: expected host:port, got '" + c.listen + "'");
  }
  if (c.reader_tokens_file.empty() && c.writer_tokens_file.empty() && c.admin_tokens_file.empty() &&
      !c.allow_unauthenticated) {
    return Status::InvalidArgument(
        "auth: no token file given (auth.reader_tokens_file, auth.writer_tokens_file, "
        "auth.admin_tokens_file); set auth.allow_unauthenticated for a local sandbox");
  }
  if (c.limits.max_message_bytes < 1024) {
    return Status::InvalidArgument("limits.max_message_bytes: at least 1024");
  }
  if (c.limits.max_message_bytes > std::numeric_limits<int32_t>::max()) {
    return Status::InvalidArgument(
        "limits.max_message_bytes: at most 2147483647 (gRPC's message sizes are an int)");
  }
  if (c.limits.max_image_bytes > c.limits.max_message_bytes - 65536) {
    return Status::InvalidArgument(
        "limits.max_image_bytes: must leave 64 KiB below limits.max_message_bytes");
  }
  if (c.limits.max_batch_keys < 1) return Status::InvalidArgument("limits.max_batch_keys: >= 1");
  if (c.limits.max_jpeg_scans < 1) return Status::InvalidArgument("limits.max_jpeg_scans: >= 1");
  if (c.limits.image_check_threads < 1 || c.limits.image_check_threads > 64) {
    return Status::InvalidArgument("limits.image_check_threads: must be in [1, 64]");
  }
  if (c.cache_mb < 0 || c.cache_mb > (1 << 20)) {
    return Status::InvalidArgument("server.cache_mb: must be in [0, 1048576]");
  }
  if (c.limits.max_page_size < 1) return Status::InvalidArgument("limits.max_page_size: >= 1");
  if (c.limits.max_submit_streams < 1) {
    return Status::InvalidArgument("limits.max_submit_streams: >= 1");
  }
  if (c.limits.max_submit_streams_per_token < 1) {
    return Status::InvalidArgument("limits.max_submit_streams_per_token: >= 1");
  }
  if (c.limits.max_watchers_per_token < 1) {
    return Status::InvalidArgument("limits.max_watchers_per_token: >= 1");
  }
  if (c.limits.submit_idle_timeout_s < 1 || c.limits.submit_idle_timeout_s > 86400) {
    return Status::InvalidArgument("limits.submit_idle_timeout_s: must be in [1, 86400] s, got " +
                                   std::to_string(c.limits.submit_idle_timeout_s));
  }
  if (c.limits.max_stream_buffer_bytes < c.limits.max_image_bytes) {
    return Status::InvalidArgument(
        "limits.max_stream_buffer_bytes: at least limits.max_image_bytes (a crop must fit)");
  }
  for (const auto& [key, value] : {std::pair{"limits.max_page_size", c.limits.max_page_size},
                                   std::pair{"limits.max_batch_keys", c.limits.max_batch_keys}}) {
    if (value > (1 << 20)) {
      return Status::InvalidArgument(std::string(key) + ": " +
                                     OutsideRangeText(std::to_string(value), 1, 1 << 20));
    }
  }
  return ValidateWorkConfig(c);
}

Status ValidateWorkConfig(const ServeConfig& c) {
  if (c.shards < 0 || c.shards > 4096) {
    return Status::InvalidArgument("bank.shards: must be 0..4096");
  }
  VISA_RETURN_IF_ERROR(
      storage::ValidateReauditPolicy(c.reaudit, "reaudit.below_reliability", "reaudit.max_views"));
  if (c.max_crop_pixels < 0) {
    return Status::InvalidArgument("vlm.max_crop_pixels: must be >= 0 (0 = off)");
  }
  if (c.max_response_bytes < 1024 ||
      c.max_response_bytes > static_cast<int64_t>(kMaxRawResponseBytes)) {
    return Status::InvalidArgument("vlm.max_response_bytes: must be in [1024, " +
                                   std::to_string(kMaxRawResponseBytes) +
                                   "] (an answer is stored whole as the audit's raw_response)");
  }
  // Counts that become an int and durations that become whole milliseconds are bounded here,
  // so that no value a config or a flag gives wraps or overflows on the way (1e300 seconds
  // in milliseconds is undefined behaviour; 2^32 + 1 in flight would be 1).
  struct Count {
    const char* key;
    int64_t value, lo, hi;
  };
  for (const Count& n : {Count{"vlm.max_in_flight", c.max_in_flight, 1, 4096},
                         Count{"vlm.max_attempts", c.max_attempts, 1, 1000},
                         Count{"workers.lease_batch", c.lease_batch, 1, 1 << 20}}) {
    if (n.value < n.lo || n.value > n.hi) {
      return Status::InvalidArgument(std::string(n.key) + ": " +
                                     OutsideRangeText(std::to_string(n.value), n.lo, n.hi));
    }
  }
  if (c.lease_s < 1) return Status::InvalidArgument("workers.lease_s: at least 1 second");
  if (c.keepalive_time_s < 1) {
    return Status::InvalidArgument("server.keepalive_time_s: at least 1 second");
  }
  if (c.keepalive_timeout_s < 1) {
    return Status::InvalidArgument("server.keepalive_timeout_s: at least 1 second");
  }
  struct Seconds {
    const char* key;
    double value;
    // The VLM client refuses a timeout under 1 ms (0 is not "none"): `visa serve` and
    // `visa audit` both say so here, naming the key, before the client is made.
    bool vlm_timeout = false;
  };
  for (const Seconds& d :
       {Seconds{"vlm.connect_timeout_s", c.connect_timeout_s, true},
        Seconds{"vlm.request_timeout_s", c.request_timeout_s, true},
        Seconds{"workers.lease_s", c.lease_s}, Seconds{"workers.drain_s", c.drain_s},
        Seconds{"server.keepalive_time_s", c.keepalive_time_s},
        Seconds{"server.keepalive_timeout_s", c.keepalive_timeout_s},
        Seconds{"server.keepalive_min_client_interval_s", c.keepalive_min_client_interval_s}}) {
    if (d.vlm_timeout && !(d.value > 0)) {
      return Status::InvalidArgument(std::string(d.key) + ": must be > 0 seconds");
    }
    if (d.vlm_timeout && d.value < 0.001) {
      return Status::InvalidArgument(std::string(d.key) + ": must be at least 0.001 seconds");
    }
    if (!MillisOfSeconds(d.value)) {
      return Status::InvalidArgument(std::string(d.key) + ": " + ShortNumber(d.value) +
                                     " is not a duration in [0, 2147483.647] seconds");
    }
  }
  return Status::Ok();
}

}  // namespace visa::config
