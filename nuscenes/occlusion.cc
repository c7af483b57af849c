#include "nuscenes/occlusion.h"

#include <algorithm>
#include <numeric>
#include <utility>

namespace visa::nuscenes {

double UnionAreaWithin(const Box2D& clip, const std::vector<Box2D>& rects) {
  std::vector<Box2D> r;
  r.reserve(rects.size());
  for (const Box2D& b : rects) {
    Box2D c{std::max(b.x0, clip.x0), std::max(b.y0, clip.y0), std::min(b.x1, clip.x1),
            std::min(b.y1, clip.y1)};
    if (c.x1 > c.x0 && c.y1 > c.y0) r.push_back(c);
  }
  if (r.empty()) return 0;
  if (r.size() == 1) return r[0].width() * r[0].height();
  std::vector<double> xs;
  xs.reserve(2 * r.size());
  for (const Box2D& b : r) {
    xs.push_back(b.x0);
    xs.push_back(b.x1);
  }
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  double area = 0;
  std::vector<std::pair<double, double>> spans;
  for (size_t i = 0; i + 1 < xs.size(); ++i) {
    const double xa = xs[i], xb = xs[i + 1];
    spans.clear();
    for (const Box2D& b : r) {
      if (b.x0 <= xa && b.x1 >= xb) spans.emplace_back(b.y0, b.y1);
    }
    if (spans.empty()) continue;
    std::sort(spans.begin(), spans.end());
    double covered = 0, lo = spans[0].first, hi = spans[0].second;
    for (size_t k = 1; k < spans.size(); ++k) {
      if (spans[k].first > hi) {
        covered += hi - lo;
        lo = spans[k].first;
        hi = spans[k].second;
      } else {
        hi = std::max(hi, spans[k].second);
      }
    }
    covered += hi - lo;
    area += covered * (xb - xa);
  }
  return area;
}

std::vector<double> VisibleRatios(const std::vector<Box2D>& boxes,
                                  const std::vector<double>& depths) {
  const size_t n = boxes.size();
  std::vector<double> ratio(n, 0);
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return depths[a] < depths[b]; });
  std::vector<Box2D> nearer;
  for (size_t oi = 0; oi < n; ++oi) {
    const size_t i = order[oi];
    const Box2D& t = boxes[i];
    const double area = t.width() * t.height();
    if (area > 0) {
      nearer.clear();
      for (size_t oj = 0; oj < oi; ++oj) {
        const size_t j = order[oj];
        if (depths[j] < depths[i]) nearer.push_back(boxes[j]);
      }
      ratio[i] = std::clamp(1.0 - UnionAreaWithin(t, nearer) / area, 0.0, 1.0);
    }
  }
  return ratio;
}

}  // namespace visa::nuscenes
