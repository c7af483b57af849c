#include <fstream>
#include <iostream>
#include <sstream>

#include "app/trainer_commands.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "fileio/regular_file.h"
#include "trainer/loss_json.h"

namespace visa::app {

int RunLoss(const cli::Args& args) {
  cli::FlagSet flags("visa loss",
                     "Computes the VISA losses (L_tax, L_attr, L_graph, total) of one frame and "
                     "d(total)/d(logit)\nfor every row of logits used, from a JSON frame (the "
                     "gathered logits of each box, the\naudits and the options; format in "
                     "docs/loss_input.md). Prints JSON.",
                     "visa loss --in frame.json --pretty");
  std::string input, output;
  bool pretty = false;
  flags.String("in", &input, "the frame as JSON ('-' for stdin)", /*required=*/true);
  flags.String("out", &output, "write the JSON here instead of stdout");
  flags.Bool("pretty", &pretty, "indent the JSON");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;

  std::string text;
  if (input == "-") {
    std::stringstream in;
    in << std::cin.rdbuf();
    text = in.str();
  } else {
    StatusOr<std::string> file = fileio::ReadFileToString(input);
    if (!file.ok()) return cli::Fail("visa loss", "--in " + input + ": cannot open");
    text = std::move(file).value();
  }
  nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) return cli::Fail("visa loss", "--in " + input + ": not valid JSON");
  StatusOr<nlohmann::json> out = trainer::ComputeLossJson(j);
  if (!out.ok()) return cli::Fail("visa loss", out.status().WithContext(input));
  // A loss of 0 that used no box is said on stderr too, where a user running it will see it.
  for (const auto& w : (*out)["warnings"]) {
    cli::Warn("visa loss", w.get<std::string>());
  }
  std::string dump = out->dump(pretty ? 2 : -1) + "\n";
  if (output.empty()) {
    std::cout << dump;
    return 0;
  }
  std::ofstream f(output, std::ios::binary | std::ios::trunc);
  f << dump;
  if (!f) return cli::Fail("visa loss", "--out " + output + ": cannot write");
  return 0;
}

}  // namespace visa::app
