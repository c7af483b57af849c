// A small command-line flag parser for the `visa` subcommands.
//
//   FlagSet flags("visa export", "Writes every audit of a bank as JSONL, in key order.",
//                 "visa export --bank bank/ --out audits.jsonl");
//   std::string bank; int64_t threads = 2;
//   flags.String("bank", &bank, "bank directory", /*required=*/true);
//   flags.Int("threads", &threads, "worker threads");
//   if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;   // --help -> 0, error -> 2
//
// Accepts `--name value` and `--name=value`; bools as `--name` or `--name=true|false`.
// Errors name the flag ("--threads: expected an integer, got 'x'"). A flag's old name
// (cli/flag_renames.h, by the command name) sets the flag and leaves a warning naming the new
// one; an unknown flag that is another command's old name suggests its new name. Not thread
// safe.
#ifndef VISA_CLI_FLAGS_H_
#define VISA_CLI_FLAGS_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/status.h"

namespace visa::cli {

class FlagSet {
 public:
  FlagSet(std::string command, std::string summary, std::string example);

  void String(const std::string& name, std::string* out, const std::string& help,
              bool required = false);
  void Int(const std::string& name, int64_t* out, const std::string& help, bool required = false);
  void Double(const std::string& name, double* out, const std::string& help, bool required = false);
  void Bool(const std::string& name, bool* out, const std::string& help);
  // Positional arguments (after the flags or between them) go to *out; without this call a
  // positional argument is an error. The usage line shows `name` once ("[flags] KEY").
  void Positional(const std::string& name, std::vector<std::string>* out, const std::string& help);
  // Positional for a command that takes a fixed list of positionals: the usage line names each,
  // in order ("[flags] A B"), and so does the help line ("A, B: ..."). The count is the
  // command's to check (its error can say what each one is).
  void Positionals(const std::vector<std::string>& names, std::vector<std::string>* out,
                   const std::string& help);

  // The "(default ...)" the help shows for a flag already declared, in place of its value at
  // the declaration (a sentinel such as -1 reads better as "off").
  void DefaultText(const std::string& name, const std::string& text);

  // Parses; OK with help_requested() true when --help or -h was given.
  Status Parse(const std::vector<std::string>& args);
  bool help_requested() const { return help_; }
  // The old flag names the last Parse met, one line each ("--inflight is now
  // --vlm-max-in-flight: ...").
  const std::vector<std::string>& warnings() const { return warnings_; }
  // Parses; prints the warnings to stderr ("<command>: <warning>"); on --help prints Usage()
  // to stdout and returns 0; on error prints the error and a hint to stderr and returns 2;
  // otherwise returns -1 (go on).
  int ParseOrExit(const std::vector<std::string>& args);

  std::string Usage() const;
  // Whether the flag was given on the command line.
  bool Given(const std::string& name) const;

 private:
  enum class Kind { kString, kInt, kDouble, kBool };
  struct Flag {
    std::string name;
    Kind kind;
    void* out;
    std::string help;
    bool required;
    std::string default_text;
    bool given = false;
  };
  Flag* Find(const std::string& name);
  // The flag an unknown name stands for: its new name when it is this command's old one (a
  // warning is recorded); nullptr with *error set otherwise.
  Flag* FindRenamed(const std::string& name, Status* error);
  Status Set(Flag& f, const std::string& value);

  std::string command_, summary_, example_;
  std::vector<Flag> flags_;
  std::vector<std::string>* positional_ = nullptr;
  std::vector<std::string> positional_names_;
  std::string positional_help_;
  bool help_ = false;
  std::vector<std::string> warnings_;
};

// The items of a comma-separated flag value ("a, b,,c" -> {"a", "b", "c"}): each trimmed of
// spaces and tabs, empty ones dropped. What every list flag (`--vlm-endpoints`, `--vlm`) reads.
std::vector<std::string> SplitList(const std::string& value);

// A --manifest flag given as a directory becomes <dir>/manifest.jsonl (what `visa extract`
// writes), said on stderr as "<command>: --manifest <dir> is a directory: using ...". Returns
// false, with the error on stderr, for a directory without one.
bool ResolveManifestFlag(const std::string& command, std::string* manifest);

}  // namespace visa::cli

#endif  // VISA_CLI_FLAGS_H_
