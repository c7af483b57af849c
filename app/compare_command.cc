#include "app/compare_command.h"

#include <filesystem>
#include <iostream>
#include <memory>

#include "app/path_kinds.h"
#include "cli/errors.h"
#include "cli/flags.h"
#include "report/compare.h"
#include "report/compare_gallery.h"
#include "report/crop_files.h"
#include "storage/bank.h"

namespace visa::app {
namespace {

constexpr char kCompareCmd[] = "visa compare";

StatusOr<std::unique_ptr<storage::Bank>> OpenBankToCompare(const std::string& dir,
                                                           const char* which) {
  storage::BankOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<storage::Bank>> bank = storage::Bank::Open(dir, o);
  if (!bank.ok()) {
    if (std::string why = WrongKindOfPath(which, dir, PathUse::kBank); !why.empty()) {
      return Status(bank.status().code(), why);
    }
    return bank.status().WithContext(std::string(which) + " " + dir);
  }
  return bank;
}

// What is wrong with the positionals and flags ("" when nothing).
std::string CompareFlagsProblem(const std::vector<std::string>& banks, int64_t max_listed,
                                const std::string& crops_dir, const std::string& gallery_dir) {
  if (banks.size() != 2) {
    return "expected two bank directories (A B), got " + std::to_string(banks.size()) +
           "; e.g. visa compare bank-a/ bank-b/";
  }
  if (max_listed < 0 || max_listed > 10000) {
    return "--max: must be in [0, 10000], got " + std::to_string(max_listed);
  }
  if (!crops_dir.empty() && gallery_dir.empty()) {
    return "--crops is for the gallery's images: give --gallery DIR too";
  }
  if (!crops_dir.empty()) {
    if (std::string why = WrongKindOfPath("--crops", crops_dir, PathUse::kCropDirectory);
        !why.empty()) {
      return why;
    }
  }
  if (!gallery_dir.empty()) return WrongKindOfPath("--gallery", gallery_dir, PathUse::kPageToWrite);
  return "";
}

// Writes the page of the disagreements to `gallery_dir`, with the images under `crops_dir`
// (if given), and says on stderr where it is and which images it lacks.
Status WriteDisagreementGallery(const report::TeacherComparison& c, const std::string& gallery_dir,
                                const std::string& crops_dir) {
  std::unique_ptr<report::CropFiles> files;
  report::CropLoader loader;
  if (!crops_dir.empty()) {
    files = std::make_unique<report::CropFiles>(crops_dir);
    loader = files->Loader();
  }
  StatusOr<report::CompareGallerySummary> g =
      report::WriteCompareGallery(c, files ? &loader : nullptr, gallery_dir, {});
  if (!g.ok()) return g.status().WithContext("--gallery " + gallery_dir);
  cli::Note(kCompareCmd, "gallery of " + std::to_string(g->shown) + " disagreements: open " +
                             (std::filesystem::path(gallery_dir) / "index.html").string());
  if (!files) {
    cli::Warn(kCompareCmd,
              "no crop images (a bank drops them once a crop is audited): pass --crops DIR, the "
              "directory of the crop manifest, to show them");
  } else if (g->missing_images > 0) {
    std::string missing = std::to_string(g->missing_images) + " of " + std::to_string(g->shown) +
                          " crops have no image under --crops " + crops_dir;
    if (!files->first_missing().empty()) {
      missing += " (first looked for: " + files->first_missing() + ")";
    }
    cli::Warn(kCompareCmd, missing);
  }
  return Status::Ok();
}

}  // namespace

int RunCompare(const cli::Args& args) {
  cli::FlagSet flags(
      kCompareCmd,
      "Compares two audit banks of the same crops made by different teachers (VLM model or "
      "prompt version): the teachers each bank records, the keys in both / only in one, the "
      "agreement between the two teachers' classes (overall and per annotation class), each "
      "teacher's closed-set agreement with the annotation and its reliability calibration (the "
      "bins of `visa stats`, paper Table 8), attribute agreement per key, and the crops where "
      "they disagree. Invalid and failed audits are counted apart, never as agreement. A "
      "trainer uses a teacher by serving its bank (`visa serve --bank DIR`).",
      "visa compare bank-qwen/ bank-other/ --gallery cmp/ --crops crops/");
  std::vector<std::string> banks;
  std::string gallery_dir, crops_dir;
  bool json = false;
  int64_t max_listed = 480;
  flags.Positionals({"A", "B"}, &banks, "the two bank directories, A then B");
  flags.Bool("json", &json, "print JSON for scripts instead of aligned text (docs/compare.md)");
  flags.String("gallery", &gallery_dir,
               "also write an HTML page of the disagreements, side by side, to this directory");
  flags.String("crops", &crops_dir,
               "directory of the crop manifest, for the gallery's images (banks drop images once "
               "audited)");
  flags.Int("max", &max_listed, "disagreements listed (and shown in the gallery), at most");
  bool by_instance = false;
  flags.Bool("by-instance", &by_instance,
             "compare each instance's chosen audit (what trainers read), matched on the instance "
             "key, instead of every view's audit key by key (views <instance>#v<k> apart)");
  if (int rc = flags.ParseOrExit(args); rc >= 0) return rc;
  if (std::string why = CompareFlagsProblem(banks, max_listed, crops_dir, gallery_dir);
      !why.empty()) {
    return cli::Fail(kCompareCmd, why, cli::kExitUsage);
  }
  auto a = OpenBankToCompare(banks[0], "bank A");
  if (!a.ok()) return cli::Fail(kCompareCmd, a.status());
  auto b = OpenBankToCompare(banks[1], "bank B");
  if (!b.ok()) return cli::Fail(kCompareCmd, b.status());
  report::CompareOptions o;
  o.max_listed = static_cast<int>(max_listed);
  o.by_instance = by_instance;
  StatusOr<report::TeacherComparison> c = report::CompareBanks(**a, **b, o);
  if (!c.ok()) return cli::Fail(kCompareCmd, c.status());

  if (!gallery_dir.empty()) {
    Status g = WriteDisagreementGallery(*c, gallery_dir, crops_dir);
    if (!g.ok()) return cli::Fail(kCompareCmd, g);
  }
  if (json) {
    std::cout << report::ComparisonToJson(*c).dump(2) << "\n";
  } else {
    std::cout << report::FormatComparison(*c);
  }
  return 0;
}

}  // namespace visa::app
