#include "nuscenes/splits.h"

#include <cstdio>
#include <fstream>
#include <set>
#include <utility>

namespace visa::nuscenes {
namespace {

using Range = std::pair<int, int>;  // scene numbers, inclusive

// The devkit's lists, written as runs of consecutive scene numbers.
constexpr Range kTrain[] = {
    {1, 2},       {4, 11},      {19, 34},   {41, 76},   {120, 135}, {138, 139},  {149, 152},
    {154, 155},   {157, 168},   {170, 185}, {187, 188}, {190, 196}, {199, 200},  {202, 204},
    {206, 214},   {218, 220},   {222, 222}, {224, 264}, {283, 306}, {315, 318},  {321, 321},
    {323, 324},   {328, 328},   {347, 386}, {388, 403}, {405, 408}, {410, 459},  {461, 465},
    {467, 469},   {471, 472},   {474, 480}, {499, 502}, {504, 515}, {517, 518},  {525, 539},
    {541, 546},   {566, 566},   {568, 568}, {570, 578}, {580, 580}, {582, 600},  {639, 679},
    {681, 681},   {683, 689},   {695, 698}, {700, 701}, {703, 719}, {726, 728},  {730, 731},
    {733, 741},   {744, 744},   {746, 747}, {749, 752}, {757, 765}, {767, 769},  {786, 787},
    {789, 792},   {803, 806},   {808, 813}, {815, 817}, {819, 822}, {847, 856},  {858, 858},
    {860, 866},   {868, 873},   {875, 878}, {880, 880}, {882, 903}, {945, 945},  {947, 947},
    {949, 949},   {952, 953},   {955, 961}, {975, 984}, {988, 992}, {994, 1025}, {1044, 1058},
    {1074, 1102}, {1104, 1110},
};
constexpr Range kVal[] = {
    {3, 3},     {12, 18},   {35, 36},   {38, 39},   {92, 110},    {221, 221}, {268, 278},
    {329, 332}, {344, 346}, {519, 524}, {552, 565}, {625, 627},   {629, 630}, {632, 638},
    {770, 771}, {775, 775}, {777, 778}, {780, 784}, {794, 800},   {802, 802}, {904, 917},
    {919, 931}, {962, 963}, {966, 969}, {971, 972}, {1059, 1073},
};
constexpr Range kTest[] = {
    {77, 91},   {111, 119}, {140, 140}, {142, 148}, {265, 266}, {279, 282},
    {307, 314}, {333, 343}, {481, 498}, {547, 551}, {601, 604}, {606, 624},
    {827, 831}, {833, 842}, {844, 846}, {932, 933}, {935, 943}, {1026, 1043},
};
constexpr int kMiniTrain[] = {61, 553, 655, 757, 796, 1077, 1094, 1100};
constexpr int kMiniVal[] = {103, 916};

std::string SceneName(int n) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "scene-%04d", n);
  return buf;
}

template <size_t N>
std::vector<std::string> FromRanges(const Range (&ranges)[N]) {
  std::vector<std::string> out;
  for (const auto& [a, b] : ranges) {
    for (int n = a; n <= b; ++n) out.push_back(SceneName(n));
  }
  return out;
}

template <size_t N>
std::vector<std::string> FromList(const int (&list)[N]) {
  std::vector<std::string> out;
  for (int n : list) out.push_back(SceneName(n));
  return out;
}

bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

}  // namespace

StatusOr<std::vector<std::string>> SplitScenes(std::string_view split, std::string_view version) {
  const bool mini = EndsWith(version, "mini"), trainval = EndsWith(version, "trainval"),
             test = EndsWith(version, "test");
  auto mismatch = [&]() {
    return Status::InvalidArgument("split '" + std::string(split) + "' does not belong to " +
                                   std::string(version));
  };
  if (split == "train" || split == "val") {
    if (mini) return split == "train" ? FromList(kMiniTrain) : FromList(kMiniVal);
    if (!trainval) return mismatch();
    return split == "train" ? FromRanges(kTrain) : FromRanges(kVal);
  }
  if (split == "mini_train" || split == "mini_val") {
    if (!mini) return mismatch();
    return split == "mini_train" ? FromList(kMiniTrain) : FromList(kMiniVal);
  }
  if (split == "test") {
    if (!test) return mismatch();
    return FromRanges(kTest);
  }
  return Status::InvalidArgument("unknown split '" + std::string(split) +
                                 "' (train, val, test, mini_train, mini_val)");
}

StatusOr<std::vector<std::string>> ReadSceneList(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::NotFound("cannot open scene list " + path);
  std::vector<std::string> out;
  std::set<std::string> seen;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    size_t b = line.find_first_not_of(" \t\r"), e = line.find_last_not_of(" \t\r");
    if (b == std::string::npos || line[b] == '#') continue;
    std::string name = line.substr(b, e - b + 1);
    if (name.find_first_of(" \t,") != std::string::npos) {
      return Status::InvalidArgument(path + ":" + std::to_string(n) + ": '" + name +
                                     "' is not one scene name");
    }
    if (!seen.insert(name).second) {
      return Status::InvalidArgument(path + ":" + std::to_string(n) + ": scene '" + name +
                                     "' listed twice");
    }
    out.push_back(std::move(name));
  }
  if (out.empty()) return Status::InvalidArgument("scene list " + path + " names no scene");
  return out;
}

}  // namespace visa::nuscenes
