// "Did you mean": the closest of a set of known names to a name that matched none of them, by
// edit distance (insertions, deletions, substitutions and swaps of neighbours, each costing 1;
// case ignored). Used by the command line (unknown commands, flags, option names, classes) and
// the Python bindings.
//
//   Closest("--trheads", {"threads", "bank"}) -> "threads"
//   DidYouMean("buss", names)                 -> " (did you mean 'bus'?)" or ""
//   UnknownClassMessage("buss")               -> "'buss' is not an object class (did you ...
//
// Thread safety: pure functions.
#ifndef VISA_CORE_SUGGEST_H_
#define VISA_CORE_SUGGEST_H_

#include <string>
#include <string_view>
#include <vector>

namespace visa {

// Optimal-string-alignment distance between a and b, ignoring ASCII case.
int EditDistance(std::string_view a, std::string_view b);

// The candidate nearest to `given`, or "" when none is near enough to be a likely typo (distance
// at most max(1, length / 3) of the longer name). The first of equally near candidates wins.
std::string Closest(std::string_view given, const std::vector<std::string>& candidates);

// " (did you mean 'X'?)" for Closest's answer, or "" when there is none.
std::string DidYouMean(std::string_view given, const std::vector<std::string>& candidates);

// "'buss' is not an object class (did you mean 'bus'?); the classes are barrier, bicycle, bus,
// car, construction_vehicle, motorcycle, pedestrian, traffic_cone, trailer, truck"
std::string UnknownClassMessage(std::string_view given);

}  // namespace visa

#endif  // VISA_CORE_SUGGEST_H_
