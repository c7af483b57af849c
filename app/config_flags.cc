#include "app/config_flags.h"

#include "core/prompt.h"

namespace visa::app {

bool ConfigFlags::AuditTakes(std::string_view key) {
  if (key == "bank.read_only" || key == "workers.start_paused") return false;
  for (std::string_view section : {"bank.", "vlm.", "workers.", "reaudit."}) {
    if (key.substr(0, section.size()) == section) return true;
  }
  return false;
}

void ConfigFlags::Register(cli::FlagSet* flags, Keys keys) {
  for (const server::ServeOption& o : server::ServeOptions()) {
    if (keys == kAuditKeys && !AuditTakes(o.key)) continue;
    registered_.push_back(&o);
    const std::string name = server::FlagNameOf(o.key);
    const std::string help = std::string(o.help) + " [" + o.key + "]";
    std::visit(
        [&](auto m) {
          using M = decltype(m);
          if constexpr (std::is_same_v<M, std::string server::ServeConfig::*>) {
            flags->String(name, &(values_.*m), help);
          } else if constexpr (std::is_same_v<M, int64_t server::ServeConfig::*>) {
            flags->Int(name, &(values_.*m), help);
          } else if constexpr (std::is_same_v<M, int64_t audit::Limits::*>) {
            flags->Int(name, &(values_.limits.*m), help);
          } else if constexpr (std::is_same_v<M, double server::ServeConfig::*>) {
            flags->Double(name, &(values_.*m), help);
          } else if constexpr (std::is_same_v<M, bool server::ServeConfig::*>) {
            flags->Bool(name, &(values_.*m), help);
          } else {
            flags->String(name, &lists_[o.key], help);  // the help says comma-separated
          }
        },
        o.member);
  }
  // The re-audit options' "not given" values read as what they mean.
  flags->DefaultText(server::FlagNameOf("reaudit.below_reliability"), "off");
  flags->DefaultText(server::FlagNameOf("reaudit.max_views"), "8, every view");
}

Status ConfigFlags::Apply(const cli::FlagSet& flags, server::ServeConfig* cfg) const {
  for (const server::ServeOption* o : registered_) {
    const std::string name = server::FlagNameOf(o->key);
    if (!flags.Given(name)) continue;
    std::visit(
        [&](auto m) {
          using M = decltype(m);
          if constexpr (std::is_same_v<M, int64_t audit::Limits::*>) {
            cfg->limits.*m = values_.limits.*m;
          } else if constexpr (std::is_same_v<M, std::vector<std::string> server::ServeConfig::*>) {
            cfg->*m = cli::SplitList(lists_.at(o->key));
          } else {
            cfg->*m = values_.*m;
          }
        },
        o->member);
    if (std::string_view(o->key) == "reaudit.below_reliability" && cfg->reaudit_below < 0) {
      return Status::InvalidArgument("--" + name + ": must be a reliability in [0, 1], got " +
                                     server::ShortNumber(cfg->reaudit_below));
    }
  }
  return Status::Ok();
}

std::string WithFlagName(const std::string& message) {
  for (const server::ServeOption& o : server::ServeOptions()) {
    const std::string key = o.key;
    if (message.rfind(key + ":", 0) == 0) {
      return key + " (--" + server::FlagNameOf(o.key) + ")" + message.substr(key.size());
    }
  }
  return message;
}

vlm::VlmClientOptions VlmOptionsOf(const server::ServeConfig& c) {
  vlm::VlmClientOptions o;
  for (const std::string& url : c.endpoints) {
    o.endpoints.push_back({url, static_cast<int>(c.max_in_flight)});
  }
  o.model = c.model;
  o.api_key_env = c.api_key_env;
  o.api_key_file = c.api_key_file;
  if (c.structured_output) o.json_schema = AuditPrompt::Get().JsonSchema().dump();
  o.connect_timeout_ms = static_cast<int>(c.connect_timeout_s * 1000);
  o.request_timeout_ms = static_cast<int>(c.request_timeout_s * 1000);
  o.max_attempts = static_cast<int>(c.max_attempts);
  o.max_response_bytes = c.max_response_bytes;
  return o;
}

}  // namespace visa::app
