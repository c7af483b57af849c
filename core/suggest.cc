#include "core/suggest.h"

#include <algorithm>
#include <cctype>

#include "core/taxonomy.h"

namespace visa {

int EditDistance(std::string_view a, std::string_view b) {
  auto lower = [](char c) {
    return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  };
  const size_t n = a.size(), m = b.size();
  // Three rows of the (n+1) x (m+1) table: the swap step looks two rows back.
  std::vector<int> prev2(m + 1), prev(m + 1), cur(m + 1);
  for (size_t j = 0; j <= m; ++j) prev[j] = static_cast<int>(j);
  for (size_t i = 1; i <= n; ++i) {
    cur[0] = static_cast<int>(i);
    for (size_t j = 1; j <= m; ++j) {
      const int cost = lower(a[i - 1]) == lower(b[j - 1]) ? 0 : 1;
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost});
      if (i > 1 && j > 1 && lower(a[i - 1]) == lower(b[j - 2]) &&
          lower(a[i - 2]) == lower(b[j - 1])) {
        cur[j] = std::min(cur[j], prev2[j - 2] + 1);
      }
    }
    std::swap(prev2, prev);
    std::swap(prev, cur);
  }
  return prev[m];
}

std::string Closest(std::string_view given, const std::vector<std::string>& candidates) {
  std::string best;
  int best_d = 0;
  for (const std::string& c : candidates) {
    const int d = EditDistance(given, c);
    const int limit = std::max<int>(1, static_cast<int>(std::max(given.size(), c.size())) / 3);
    if (d > limit) continue;
    if (best.empty() || d < best_d) {
      best = c;
      best_d = d;
    }
  }
  return best;
}

std::string DidYouMean(std::string_view given, const std::vector<std::string>& candidates) {
  std::string c = Closest(given, candidates);
  return c.empty() ? "" : " (did you mean '" + c + "'?)";
}

std::string UnknownClassMessage(std::string_view given) {
  std::vector<std::string> names;
  std::string all;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    names.emplace_back(ObjectClassName(ObjectClassAt(i)));
    all += (all.empty() ? "" : ", ") + names.back();
  }
  return "'" + std::string(given) + "' is not an object class" + DidYouMean(given, names) +
         "; the classes are " + all;
}

}  // namespace visa
