#include "cli/flags.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>

#include "cli/errors.h"
#include "cli/flag_renames.h"
#include "core/suggest.h"

namespace visa::cli {

FlagSet::FlagSet(std::string command, std::string summary, std::string example)
    : command_(std::move(command)), summary_(std::move(summary)), example_(std::move(example)) {}

void FlagSet::String(const std::string& name, std::string* out, const std::string& help,
                     bool required) {
  flags_.push_back({name, Kind::kString, out, help, required, out->empty() ? "" : *out});
}

void FlagSet::Int(const std::string& name, int64_t* out, const std::string& help, bool required) {
  flags_.push_back({name, Kind::kInt, out, help, required, std::to_string(*out)});
}

void FlagSet::Double(const std::string& name, double* out, const std::string& help, bool required) {
  std::ostringstream s;
  s << *out;
  flags_.push_back({name, Kind::kDouble, out, help, required, s.str()});
}

void FlagSet::Bool(const std::string& name, bool* out, const std::string& help) {
  flags_.push_back({name, Kind::kBool, out, help, false, *out ? "true" : ""});
}

void FlagSet::Positional(const std::string& name, std::vector<std::string>* out,
                         const std::string& help) {
  Positionals({name}, out, help);
}

void FlagSet::Positionals(const std::vector<std::string>& names, std::vector<std::string>* out,
                          const std::string& help) {
  positional_ = out;
  positional_names_ = names;
  positional_help_ = help;
}

FlagSet::Flag* FlagSet::Find(const std::string& name) {
  for (Flag& f : flags_) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

FlagSet::Flag* FlagSet::FindRenamed(const std::string& name, Status* error) {
  std::string guess;
  for (const FlagRename& r : FlagRenames()) {
    if (name != r.old_name) continue;
    Flag* renamed = Find(r.new_name);
    if (renamed == nullptr) continue;
    if (command_ == r.command) {
      warnings_.push_back("--" + name + " is now --" + r.new_name +
                          ": the old name still works, but give --" + r.new_name);
      return renamed;
    }
    guess = r.new_name;  // another command's old name for this one's setting
  }
  if (guess.empty()) {
    std::vector<std::string> names;
    for (const Flag& k : flags_) names.push_back(k.name);
    guess = Closest(name, names);
  }
  *error = Status::InvalidArgument("unknown flag --" + name +
                                   (guess.empty() ? "" : " (did you mean --" + guess + "?)"));
  return nullptr;
}

void FlagSet::DefaultText(const std::string& name, const std::string& text) {
  if (Flag* f = Find(name)) f->default_text = text;
}

bool FlagSet::Given(const std::string& name) const {
  for (const Flag& f : flags_) {
    if (f.name == name) return f.given;
  }
  return false;
}

Status FlagSet::Set(Flag& f, const std::string& value) {
  const std::string where = "--" + f.name + ": ";
  switch (f.kind) {
    case Kind::kString:
      *static_cast<std::string*>(f.out) = value;
      break;
    case Kind::kInt: {
      errno = 0;
      char* end = nullptr;
      long long v = std::strtoll(value.c_str(), &end, 10);
      if (value.empty() || *end != '\0' || errno == ERANGE) {
        return Status::InvalidArgument(where + "expected an integer, got '" + value + "'");
      }
      *static_cast<int64_t*>(f.out) = v;
      break;
    }
    case Kind::kDouble: {
      errno = 0;
      char* end = nullptr;
      double v = std::strtod(value.c_str(), &end);
      if (value.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
        return Status::InvalidArgument(where + "expected a number, got '" + value + "'");
      }
      *static_cast<double*>(f.out) = v;
      break;
    }
    case Kind::kBool:
      if (value == "true" || value == "1" || value == "yes") {
        *static_cast<bool*>(f.out) = true;
      } else if (value == "false" || value == "0" || value == "no") {
        *static_cast<bool*>(f.out) = false;
      } else {
        return Status::InvalidArgument(where + "expected true or false, got '" + value + "'");
      }
      break;
  }
  f.given = true;
  return Status::Ok();
}

Status FlagSet::Parse(const std::vector<std::string>& args) {
  warnings_.clear();
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--help" || a == "-h") {
      help_ = true;
      return Status::Ok();
    }
    if (a.rfind("--", 0) != 0 || a == "--") {
      if (positional_ == nullptr) {
        return Status::InvalidArgument("unexpected argument '" + a + "'");
      }
      positional_->push_back(a);
      continue;
    }
    std::string name = a.substr(2);
    std::optional<std::string> value;
    if (size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    Flag* f = Find(name);
    if (f == nullptr) {
      Status unknown;
      f = FindRenamed(name, &unknown);
      if (f == nullptr) return unknown;
    }
    if (!value) {
      if (f->kind == Kind::kBool) {
        value = "true";
      } else if (i + 1 < args.size()) {
        value = args[++i];
      } else {
        return Status::InvalidArgument("--" + name + ": missing value");
      }
    }
    VISA_RETURN_IF_ERROR(Set(*f, *value));
  }
  for (const Flag& f : flags_) {
    if (f.required && !f.given) return Status::InvalidArgument("--" + f.name + " is required");
  }
  return Status::Ok();
}

int FlagSet::ParseOrExit(const std::vector<std::string>& args) {
  Status s = Parse(args);
  for (const std::string& w : warnings_) Warn(command_, w);
  if (!s.ok()) return FailUsage(command_, s.message());
  if (help_) {
    std::cout << Usage();
    return 0;
  }
  return -1;
}

std::string FlagSet::Usage() const {
  std::ostringstream o;
  o << "Usage: " << command_ << " [flags]";
  for (const std::string& name : positional_names_) o << " " << name;
  o << "\n\n" << summary_ << "\n\nFlags:\n";
  for (const Flag& f : flags_) {
    std::string left = "  --" + f.name;
    if (f.kind != Kind::kBool) left += f.kind == Kind::kString ? " STR" : " N";
    o << left;
    for (size_t n = left.size(); n < 28; ++n) o << ' ';
    o << ' ' << f.help;
    if (f.required)
      o << " (required)";
    else if (!f.default_text.empty())
      o << " (default " << f.default_text << ")";
    o << "\n";
  }
  if (positional_ != nullptr) {
    o << " ";
    for (size_t i = 0; i < positional_names_.size(); ++i) {
      o << (i == 0 ? " " : ", ") << positional_names_[i];
    }
    o << ": " << positional_help_ << "\n";
  }
  o << "  --help                       this text\n";
  std::string renamed;
  for (const FlagRename& r : FlagRenames()) {
    if (command_ == r.command)
      renamed += "  --" + std::string(r.old_name) + " -> --" + r.new_name + "\n";
  }
  if (!renamed.empty()) o << "\nOld names (still accepted, with a warning):\n" << renamed;
  if (!example_.empty()) o << "\nExample:\n  " << example_ << "\n";
  return o.str();
}

bool ResolveManifestFlag(const std::string& command, std::string* manifest) {
  std::error_code ec;
  if (!std::filesystem::is_directory(*manifest, ec)) return true;
  const std::string inside = (std::filesystem::path(*manifest) / "manifest.jsonl").string();
  if (!std::filesystem::is_regular_file(inside, ec)) {
    Fail(command, "--manifest " + *manifest +
                      " is a directory without a manifest.jsonl: give the crop manifest (JSONL) "
                      "that `visa extract` wrote");
    return false;
  }
  Note(command, "--manifest " + *manifest + " is a directory: using " + inside);
  *manifest = inside;
  return true;
}

std::vector<std::string> SplitList(const std::string& value) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= value.size()) {
    size_t end = value.find(',', start);
    if (end == std::string::npos) end = value.size();
    const size_t a = value.find_first_not_of(" \t", start);
    if (a != std::string::npos && a < end) {
      const size_t b = value.find_last_not_of(" \t", end - 1);
      out.push_back(value.substr(a, b - a + 1));
    }
    start = end + 1;
  }
  return out;
}

}  // namespace visa::cli
