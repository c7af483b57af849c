#include "app/config_flags.h"

#include <cctype>

#include "core/prompt.h"
#include "core/view_key.h"

namespace visa::app {

bool ConfigFlags::AuditTakes(std::string_view key) {
  if (key == "bank.read_only" || key == "workers.start_paused") return false;
  for (std::string_view section : {"bank.", "vlm.", "workers.", "reaudit."}) {
    if (key.substr(0, section.size()) == section) return true;
  }
  return false;
}

void ConfigFlags::Register(cli::FlagSet* flags, Keys keys) {
  for (const config::ServeOption& o : config::ServeOptions()) {
    if (keys == kAuditKeys && !AuditTakes(o.key)) continue;
    registered_.push_back(&o);
    const std::string name = config::FlagNameOf(o.key);
    const std::string help = std::string(o.help) + " [" + o.key + "]";
    std::visit(
        [&](auto m) {
          auto* field = &config::OptionField(values_, m);
          using T = std::remove_pointer_t<decltype(field)>;
          if constexpr (std::is_same_v<T, std::string>) {
            flags->String(name, field, help);
          } else if constexpr (std::is_same_v<T, int64_t>) {
            flags->Int(name, field, help);
          } else if constexpr (std::is_same_v<T, double>) {
            flags->Double(name, field, help);
          } else if constexpr (std::is_same_v<T, bool>) {
            flags->Bool(name, field, help);
          } else {
            flags->String(name, &lists_[o.key], help);  // the help says comma-separated
          }
        },
        o.member);
  }
  // The re-audit options' defaults read as what they mean.
  flags->DefaultText(config::FlagNameOf("reaudit.below_reliability"), "off");
  flags->DefaultText(config::FlagNameOf("reaudit.max_views"),
                     std::to_string(kMaxViews) + ", every view");
}

void ConfigFlags::Apply(const cli::FlagSet& flags, config::ServeConfig* cfg) const {
  config::ServeConfig given = values_;
  for (const config::ServeOption* o : registered_) {
    if (!flags.Given(config::FlagNameOf(o->key))) continue;
    if (auto list = std::get_if<std::vector<std::string> config::ServeConfig::*>(&o->member)) {
      given.*(*list) = cli::SplitList(lists_.at(o->key));
    }
    config::CopyOption(*o, given, cfg);
  }
}

std::string WithFlagName(const std::string& message) {
  // Each key the message names, as a whole word, gets its flag after it.
  const auto word = [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.';
  };
  std::string out = message;
  for (const config::ServeOption& o : config::ServeOptions()) {
    const std::string key = o.key;
    const std::string named = key + " (--" + config::FlagNameOf(o.key) + ")";
    for (size_t at = out.find(key); at != std::string::npos; at = out.find(key, at)) {
      const size_t end = at + key.size();
      if ((at > 0 && word(out[at - 1])) || (end < out.size() && word(out[end])) ||
          out.compare(end, 3, " (-") == 0) {
        at = end;
        continue;
      }
      out.replace(at, key.size(), named);
      at += named.size();
    }
  }
  return out;
}

vlm::VlmClientOptions VlmOptionsOf(const config::ServeConfig& c) {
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
