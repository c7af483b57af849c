// One name per setting, through the real binary: every old flag name of cli/flag_renames.cc
// works in its command exactly as the new name does and warns naming the new one; another
// command's old name gets "did you mean" the new one; `visa audit` and `visa serve` show the
// options they share with the same help and default; and every `visa` command of README.md
// and docs/ names only flags its command has, by their current names.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "cli/flag_renames.h"
#include "tests/tooling/subprocess.h"

namespace {

namespace fs = std::filesystem;
using visa::testing::RunProcess;

// "visa audit" -> "audit".
std::string WordOf(const std::string& command) { return command.substr(command.find(' ') + 1); }

// The subcommands `visa --help` lists.
std::vector<std::string> Commands() {
  auto r = RunProcess({VISA_BIN, "--help"});
  EXPECT_EQ(r.exit_code, 0);
  std::vector<std::string> out;
  std::istringstream in(r.out.substr(r.out.find("Commands:\n") + 10));
  for (std::string line; std::getline(in, line) && !line.empty();) {
    std::istringstream words(line);
    std::string word;
    words >> word;
    out.push_back(word);
  }
  return out;
}

// The help line of each flag of `visa <command> --help`, by flag name (the "Flags:" block only;
// the old names listed after it are not flags).
std::map<std::string, std::string> FlagLines(const std::string& command) {
  auto r = RunProcess({VISA_BIN, command, "--help"});
  EXPECT_EQ(r.exit_code, 0) << command << ": " << r.err;
  std::map<std::string, std::string> out;
  std::istringstream in(r.out.substr(r.out.find("Flags:\n") + 7));
  for (std::string line; std::getline(in, line) && !line.empty();) {
    if (line.rfind("  --", 0) != 0) continue;
    const std::string name = line.substr(4, line.find(' ', 4) - 4);
    out[name] = line;
  }
  return out;
}

TEST(FlagNamesTest, EveryOldNameWorksAsTheNewOneAndWarnsNamingIt) {
  ASSERT_FALSE(visa::cli::FlagRenames().empty());
  for (const visa::cli::FlagRename& r : visa::cli::FlagRenames()) {
    SCOPED_TRACE(std::string(r.command) + " --" + r.old_name);
    // A value no flag takes as it is: a number flag refuses it naming the flag, a bool flag
    // too, and a path or URL flag takes it and the command goes on as far as it can.
    const std::string probe = "=visa-flag-probe";
    auto old_run =
        RunProcess({VISA_BIN, WordOf(r.command), "--" + std::string(r.old_name) + probe});
    auto new_run =
        RunProcess({VISA_BIN, WordOf(r.command), "--" + std::string(r.new_name) + probe});
    const std::string warning = std::string(r.command) + ": warning: --" + r.old_name +
                                " is now --" + r.new_name +
                                ": the old name still works, but give --" + r.new_name + "\n";
    EXPECT_EQ(old_run.exit_code, new_run.exit_code) << old_run.err;
    EXPECT_EQ(old_run.out, new_run.out);
    EXPECT_EQ(old_run.err, warning + new_run.err);
    EXPECT_EQ(new_run.err.find("unknown flag"), std::string::npos) << new_run.err;
    EXPECT_EQ(new_run.err.find(" is now "), std::string::npos) << new_run.err;
    // The help lists the new name as a flag and the old one as an old name.
    const std::map<std::string, std::string> flags = FlagLines(WordOf(r.command));
    EXPECT_EQ(flags.count(r.new_name), 1u);
    EXPECT_EQ(flags.count(r.old_name), 0u);
    auto help = RunProcess({VISA_BIN, WordOf(r.command), "--help"});
    EXPECT_NE(help.out.find("  --" + std::string(r.old_name) + " -> --" + r.new_name + "\n"),
              std::string::npos)
        << help.out;
  }
}

TEST(FlagNamesTest, AnotherCommandsOldNameSuggestsTheNewOne) {
  auto stats = RunProcess({VISA_BIN, "stats", "--bank-dir", "bank/"});
  EXPECT_EQ(stats.exit_code, 2);
  EXPECT_NE(stats.err.find("unknown flag --bank-dir (did you mean --bank?)"), std::string::npos)
      << stats.err;
  int checked = 0;
  for (const std::string& command : Commands()) {
    const std::map<std::string, std::string> flags = FlagLines(command);
    std::set<std::string> own_old_names;  // this command's own old names work
    for (const visa::cli::FlagRename& r : visa::cli::FlagRenames()) {
      if (WordOf(r.command) == command) own_old_names.insert(r.old_name);
    }
    for (const visa::cli::FlagRename& r : visa::cli::FlagRenames()) {
      if (own_old_names.count(r.old_name) != 0 || flags.count(r.new_name) == 0 ||
          flags.count(r.old_name) != 0) {
        continue;
      }
      auto run = RunProcess({VISA_BIN, command, "--" + std::string(r.old_name) + "=x"});
      EXPECT_EQ(run.exit_code, 2) << command << " --" << r.old_name;
      EXPECT_NE(run.err.find("unknown flag --" + std::string(r.old_name) + " (did you mean --" +
                             r.new_name + "?)"),
                std::string::npos)
          << command << ": " << run.err;
      ++checked;
    }
  }
  EXPECT_GE(checked, 6);  // --bank-dir in stats, get, gallery, export, import, check at least
}

// The options `visa audit` shares with `visa serve` (bank, VLM, workers, re-audit) are one
// definition: the same help line, default included, in both.
TEST(FlagNamesTest, AuditAndServeShowTheSharedOptionsAlike) {
  const std::map<std::string, std::string> audit = FlagLines("audit"), serve = FlagLines("serve");
  int shared = 0;
  for (const auto& [name, line] : audit) {
    auto it = serve.find(name);
    if (it == serve.end() || name == "config") continue;  // each says what it reads
    EXPECT_EQ(line, it->second) << name;
    ++shared;
  }
  EXPECT_GE(shared, 18);
  for (const char* name :
       {"bank", "bank-shards", "vlm-endpoints", "vlm-model", "vlm-max-in-flight",
        "vlm-request-timeout-s", "vlm-max-attempts", "vlm-api-key-env", "bank-synchronous-full",
        "workers-lease-s", "reaudit-below", "reaudit-max-views"}) {
    EXPECT_EQ(audit.count(name), 1u) << name;
    EXPECT_EQ(serve.count(name), 1u) << name;
  }
  EXPECT_NE(audit.at("reaudit-below").find("(default off)"), std::string::npos)
      << audit.at("reaudit-below");
  EXPECT_NE(audit.at("reaudit-max-views").find("(default 8, every view)"), std::string::npos)
      << audit.at("reaudit-max-views");
}

// The `visa ...` commands of a Markdown file: the lines of its code blocks (indented or fenced,
// with their `\` continuations) and its inline code spans that begin with "visa ".
std::vector<std::string> DocCommands(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  std::vector<std::string> out;
  bool fenced = false;
  const std::regex span("`(visa [^`]*)`");
  for (size_t i = 0; i < lines.size(); ++i) {
    std::string line = lines[i];
    if (line.rfind("```", 0) == 0) {
      fenced = !fenced;
      continue;
    }
    const bool code = fenced || line.rfind("    ", 0) == 0;
    if (!code) {
      for (std::sregex_iterator m(line.begin(), line.end(), span), end; m != end; ++m) {
        out.push_back((*m)[1]);
      }
      continue;
    }
    while (!line.empty() && line.back() == '\\' && i + 1 < lines.size()) {
      line.pop_back();
      line += " " + lines[++i];
    }
    const size_t at = line.find("visa ");
    if (at == std::string::npos || (at > 0 && line[at - 1] != ' ' && line[at - 1] != '/')) {
      continue;
    }
    out.push_back(line.substr(at));
  }
  return out;
}

TEST(FlagNamesTest, TheDocsCommandsNameCurrentFlagsOfTheirCommand) {
  const std::vector<std::string> commands = Commands();
  const std::set<std::string> known(commands.begin(), commands.end());
  std::map<std::string, std::map<std::string, std::string>> flags_of;
  std::vector<std::string> docs = {std::string(VISA_SOURCE_DIR) + "/README.md"};
  for (const auto& e : fs::directory_iterator(std::string(VISA_SOURCE_DIR) + "/docs")) {
    if (e.path().extension() == ".md") docs.push_back(e.path().string());
  }
  int flags_checked = 0;
  for (const std::string& doc : docs) {
    for (const std::string& command : DocCommands(doc)) {
      std::istringstream words(command);
      std::string visa, sub;
      words >> visa >> sub;
      if (known.count(sub) == 0) continue;  // prose: "visa serve's", "visa help audit"
      if (flags_of.count(sub) == 0) flags_of[sub] = FlagLines(sub);
      const std::map<std::string, std::string>& flags = flags_of[sub];
      for (std::string word; words >> word;) {
        if (word == "#" || word == "|" || word == "&&" || word == ">" || word == ";") break;
        while (!word.empty() && (word[0] == '[' || word[0] == '(')) word.erase(0, 1);
        if (word.rfind("--", 0) != 0 || word.size() < 3) continue;
        std::string name = word.substr(2);
        name = name.substr(0, name.find_first_of("=]),`/"));
        // A flag's name: "--(SubmitCrops, gRPC stream)-->" in a diagram is none.
        if (name == "help" || !std::regex_match(name, std::regex("[a-z][a-z0-9-]*"))) continue;
        EXPECT_EQ(flags.count(name), 1u) << fs::path(doc).filename().string() << ": `" << command
                                         << "`: visa " << sub << " has no flag --" << name;
        ++flags_checked;
      }
    }
  }
  EXPECT_GE(flags_checked, 100);
}

}  // namespace
