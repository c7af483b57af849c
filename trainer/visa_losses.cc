#include "trainer/visa_losses.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "trainer/det_random.h"
#include "trainer/fast_exp.h"

namespace visa::trainer {
namespace {

constexpr int kC = kNumObjectClasses;
constexpr int kA = kNumAttributes;
constexpr double kTiny = 1e-300;  // guards a log or a division against an exact zero

using ClassVec = std::array<double, kC>;
using AttrVec = std::array<double, kA>;

// Softmax rows, the two pooled distributions and the gradient accumulators of one box.
struct BoxWork {
  double* p = nullptr;          // n_inst x C: the logits, then their softmax, then the gradient
  std::vector<double> pbar;     // C, over the instance rows
  std::vector<double> pbar_g;   // C, over the graph rows
  std::vector<double> g_inst;   // d(total)/d(pbar)
  std::vector<double> g_graph;  // d(total)/d(pbar_g)
  bool used = false;
};

// Row-wise softmax of n rows of c values, in place.
void SoftmaxInPlace(double* z, int n, int c) {
  for (int v = 0; v < n; ++v) {
    double* zr = z + static_cast<size_t>(v) * c;
    double m = zr[0];
    for (int k = 1; k < c; ++k) m = std::max(m, zr[k]);
    for (int k = 0; k < c; ++k) zr[k] -= m;
  }
  ExpInPlace(z, static_cast<size_t>(n) * c);
  for (int v = 0; v < n; ++v) {
    double* pr = z + static_cast<size_t>(v) * c;
    double sum = 0;
    for (int k = 0; k < c; ++k) sum += pr[k];
    double inv = 1.0 / sum;
    for (int k = 0; k < c; ++k) pr[k] *= inv;
  }
}

void Pool(const double* p, int rows, int c, std::vector<double>* out) {
  out->assign(c, 0.0);
  for (int v = 0; v < rows; ++v) {
    const double* pr = p + static_cast<size_t>(v) * c;
    for (int k = 0; k < c; ++k) (*out)[k] += pr[k];
  }
  for (double& x : *out) x /= rows;
}

// p_obj (renormalized over the object channels) and its normalizer S.
ClassVec ObjectProbs(const std::vector<double>& pbar, const VisaOptions& o, double* s_out) {
  ClassVec p;
  double s = 0;
  for (int c = 0; c < kC; ++c) s += (p[c] = pbar[o.object_channels[c]]);
  s = std::max(s, kTiny);
  for (double& x : p) x /= s;
  *s_out = s;
  return p;
}

// The p that is projected through M: ObjectProbs (normalized), or the object channels of the
// pooled softmax as they are (raw; *s_out = 1, so the back pass adds dp unchanged).
ClassVec ProjectedProbs(const std::vector<double>& pbar, const VisaOptions& o, double* s_out) {
  if (o.attribute_projection == AttributeProjection::kNormalized)
    return ObjectProbs(pbar, o, s_out);
  ClassVec p;
  for (int c = 0; c < kC; ++c) p[c] = pbar[o.object_channels[c]];
  *s_out = 1;
  return p;
}

// u_hat = p^T M and 1 - u_hat = p^T (1 - M) for a normalized p; for a raw one (summing to at
// most 1) the complement is 1 - u_hat itself.
void AttributeProbs(const ClassVec& p, const AttributeMatrix& m, AttrVec* on, AttrVec* off) {
  on->fill(0);
  off->fill(0);
  for (int c = 0; c < kC; ++c) {
    const auto& row = m.Row(ObjectClassAt(c));
    for (int a = 0; a < kA; ++a) (row[a] ? (*on)[a] : (*off)[a]) += p[c];
  }
}

void ProjectedAttributes(const ClassVec& p, const VisaOptions& o, AttrVec* on, AttrVec* off) {
  AttributeProbs(p, o.matrix, on, off);
  if (o.attribute_projection == AttributeProjection::kRaw) {
    for (int a = 0; a < kA; ++a) (*off)[a] = 1 - (*on)[a];
  }
}

// d/dpbar from d/dp_obj through the renormalization: (dp_k - <dp, p_obj>) / S on the object
// channels, zero elsewhere; accumulated (times `scale`) into g.
void BackRenorm(const ClassVec& dp, const ClassVec& p_obj, double s, double scale,
                const VisaOptions& o, std::vector<double>* g) {
  double dot = 0;
  for (int c = 0; c < kC; ++c) dot += dp[c] * p_obj[c];
  for (int c = 0; c < kC; ++c) (*g)[o.object_channels[c]] += scale * (dp[c] - dot) / s;
}

// BackRenorm for a normalized projection; the raw one adds dp to the object channels as it is.
void BackProjection(const ClassVec& dp, const ClassVec& p, double s, double scale,
                    const VisaOptions& o, std::vector<double>* g) {
  if (o.attribute_projection == AttributeProjection::kNormalized) {
    BackRenorm(dp, p, s, scale, o, g);
    return;
  }
  for (int c = 0; c < kC; ++c) (*g)[o.object_channels[c]] += scale * dp[c];
}

// d/dp_obj from d/du_hat: M du.
ClassVec BackMatrix(const AttrVec& du, const AttributeMatrix& m) {
  ClassVec dp{};
  for (int c = 0; c < kC; ++c) {
    const auto& row = m.Row(ObjectClassAt(c));
    for (int a = 0; a < kA; ++a) {
      if (row[a]) dp[c] += du[a];
    }
  }
  return dp;
}

double Jaccard(const std::array<bool, kA>& a, const std::array<bool, kA>& b) {
  int inter = 0, uni = 0;
  for (int k = 0; k < kA; ++k) {
    inter += a[k] && b[k];
    uni += a[k] || b[k];
  }
  return uni == 0 ? 0.0 : static_cast<double>(inter) / uni;
}

bool Contains(const std::vector<ObjectClass>& v, ObjectClass c) {
  return std::find(v.begin(), v.end(), c) != v.end();
}

bool Compatible(const BoxTarget& a, const BoxTarget& b) {
  if (a.vlm_class && b.vlm_class && *a.vlm_class == *b.vlm_class) return true;
  if (a.vlm_class && Contains(b.confusion_classes, *a.vlm_class)) return true;
  if (b.vlm_class && Contains(a.confusion_classes, *b.vlm_class)) return true;
  return false;
}

// Indices of the boxes satisfying `eligible`, the `cap` lowest priorities, in priority order.
template <typename F>
std::vector<int> Select(std::span<const LossBox> boxes, int cap, F eligible) {
  std::vector<int> idx;
  for (int i = 0; i < static_cast<int>(boxes.size()); ++i) {
    if (eligible(boxes[i])) idx.push_back(i);
  }
  std::stable_sort(idx.begin(), idx.end(),
                   [&](int a, int b) { return boxes[a].priority < boxes[b].priority; });
  if (static_cast<int>(idx.size()) > std::max(cap, 0)) idx.resize(std::max(cap, 0));
  return idx;
}

Status Validate(std::span<const LossBox> boxes, int num_classes, const VisaOptions& o) {
  if (num_classes < 2) return Status::InvalidArgument("num_classes must be at least 2");
  std::array<bool, 256> seen{};
  for (int c = 0; c < kC; ++c) {
    int ch = o.object_channels[c];
    if (ch < 0 || ch >= num_classes || ch >= 256) {
      return Status::InvalidArgument("object_channels[" + std::to_string(c) +
                                     "] = " + std::to_string(ch) + " is not a channel of " +
                                     std::to_string(num_classes) + " logits");
    }
    if (seen[ch]) {
      return Status::InvalidArgument("object_channels: channel " + std::to_string(ch) +
                                     " used twice");
    }
    seen[ch] = true;
  }
  for (size_t i = 0; i < boxes.size(); ++i) {
    const LossBox& b = boxes[i];
    if (b.n_inst <= 0 || b.n_graph <= 0 || b.n_graph > b.n_inst || b.logits == nullptr) {
      return Status::InvalidArgument("box " + std::to_string(i) +
                                     ": needs 0 < n_graph <= n_inst rows of logits");
    }
  }
  return Status::Ok();
}

// What the sections of ComputeVisaLossesInPlace share: the boxes, their buffers and the
// per-box work, prepared (softmax, pooling) on a box's first use.
struct LossState {
  LossState(std::span<const LossBox> b, std::span<double* const> buf, int num_classes,
            const VisaOptions& opts)
      : boxes(b), buffers(buf), nc(num_classes), o(opts), work(b.size()) {}

  // Softmax of box i's rows in place, their pooled distributions, zero gradient accumulators.
  BoxWork& Prepare(int i) {
    BoxWork& w = work[i];
    if (w.used) return w;
    const LossBox& b = boxes[i];
    w.used = true;
    w.p = buffers[i];
    SoftmaxInPlace(w.p, b.n_inst, nc);
    Pool(w.p, b.n_inst, nc, &w.pbar);
    if (b.n_graph == b.n_inst) {
      w.pbar_g = w.pbar;
    } else {
      Pool(w.p, b.n_graph, nc, &w.pbar_g);
    }
    w.g_inst.assign(nc, 0.0);
    w.g_graph.assign(nc, 0.0);
    return w;
  }

  const std::span<const LossBox> boxes;
  const std::span<double* const> buffers;
  const int nc;
  const VisaOptions& o;
  std::vector<BoxWork> work;
};

// L_tax over its boxes: cross-entropy of the pooled softmax against the smoothed target.
void TaxLoss(const std::vector<int>& tax_set, LossState& st, LossOutput& out) {
  const VisaOptions& o = st.o;
  out.tax_boxes = static_cast<int>(tax_set.size());
  for (int i : tax_set) {
    BoxWork& w = st.Prepare(i);
    const BoxTarget& t = st.boxes[i].target;
    const double scale = t.w_tax / out.tax_boxes;
    double term = 0;
    for (int c = 0; c < kC; ++c) {
      double tc = (1 - o.alpha) * (Index(t.gt) == c ? 1.0 : 0.0) + o.alpha * t.s[c];
      if (tc == 0) continue;
      int ch = o.object_channels[c];
      double pb = std::max(w.pbar[ch], kTiny);
      term -= tc * std::log(pb);
      w.g_inst[ch] += o.lambda_tax * scale * (-tc / pb);
    }
    out.boxes[i].in_tax = true;
    out.boxes[i].tax_term = term;
    out.tax += scale * term;
  }
}

// L_attr over its boxes: binary cross-entropy of the projected attributes against the audit's.
void AttrLoss(const std::vector<int>& attr_set, LossState& st, LossOutput& out) {
  const VisaOptions& o = st.o;
  out.attr_boxes = static_cast<int>(attr_set.size());
  for (int i : attr_set) {
    BoxWork& w = st.Prepare(i);
    const BoxTarget& t = st.boxes[i].target;
    double s = 0;
    ClassVec p = ProjectedProbs(w.pbar, o, &s);
    AttrVec on, off;
    ProjectedAttributes(p, o, &on, &off);
    double bce = 0;
    AttrVec d_on{}, d_off{};
    for (int a = 0; a < kA; ++a) {
      if (t.u[a]) {
        double x = std::max(on[a], kTiny);
        bce -= std::log(x) / kA;
        d_on[a] = -1.0 / (kA * x);
      } else {
        double x = std::max(off[a], kTiny);
        bce -= std::log(x) / kA;
        d_off[a] = -1.0 / (kA * x);
      }
    }
    // d BCE / d p_obj_c = sum_a M_ca d_on_a + (1 - M_ca) d_off_a (normalized), or
    // sum_a M_ca (d_on_a - d_off_a) when off = 1 - on (raw).
    const bool raw = o.attribute_projection == AttributeProjection::kRaw;
    ClassVec dp{};
    for (int c = 0; c < kC; ++c) {
      const auto& row = o.matrix.Row(ObjectClassAt(c));
      for (int a = 0; a < kA; ++a) {
        if (raw) {
          if (row[a]) dp[c] += d_on[a] - d_off[a];
        } else {
          dp[c] += row[a] ? d_on[a] : d_off[a];
        }
      }
    }
    const double scale = t.w_attr / out.attr_boxes;
    BackProjection(dp, p, s, o.lambda_attr * scale, o, &w.g_inst);
    out.boxes[i].in_attr = true;
    out.boxes[i].attr_term = bce;
    out.attr += scale * bce;
  }
}

// A graph node's projected distribution, attributes and their gradient.
struct NodeState {
  ClassVec p;
  double s = 0;
  AttrVec u_hat{};
  double norm = 0;
  AttrVec du{};
};

// A candidate edge between graph nodes a < b (indices into the node list).
struct Cand {
  int a, b;
  bool positive;
  double jaccard;
  uint64_t prio;
};

// The nodes' projected attributes u_hat and their norms; marks the boxes as in the graph.
std::vector<NodeState> GraphNodes(const std::vector<int>& nodes, LossState& st, LossOutput& out) {
  std::vector<NodeState> ns(nodes.size());
  for (size_t n = 0; n < nodes.size(); ++n) {
    ns[n].p = ProjectedProbs(st.Prepare(nodes[n]).pbar_g, st.o, &ns[n].s);
    AttrVec off;
    AttributeProbs(ns[n].p, st.o.matrix, &ns[n].u_hat, &off);
    double sq = 0;
    for (double x : ns[n].u_hat) sq += x * x;
    ns[n].norm = std::max(std::sqrt(sq), kTiny);
    out.boxes[nodes[n]].in_graph = true;
  }
  return ns;
}

// The positive (similar attributes or compatible classes) and negative (dissimilar) pairs,
// capped at max_graph_pairs by a seeded priority.
std::vector<Cand> GraphEdges(const std::vector<int>& nodes, const LossState& st,
                             uint64_t frame_seed, LossOutput& out) {
  const VisaOptions& o = st.o;
  std::vector<Cand> cands;
  for (size_t a = 0; a < nodes.size(); ++a) {
    for (size_t b = a + 1; b < nodes.size(); ++b) {
      const BoxTarget& ta = st.boxes[nodes[a]].target;
      const BoxTarget& tb = st.boxes[nodes[b]].target;
      double jac = Jaccard(ta.u, tb.u);
      bool compat = Compatible(ta, tb);
      bool pos = jac >= o.jaccard_pos || compat;
      bool neg = !pos && jac <= o.jaccard_neg && !compat;
      if (!pos && !neg) continue;
      uint64_t pa = st.boxes[nodes[a]].priority, pb = st.boxes[nodes[b]].priority;
      uint64_t prio = MixSeed(frame_seed, MixSeed(std::min(pa, pb), std::max(pa, pb)));
      cands.push_back({static_cast<int>(a), static_cast<int>(b), pos, jac, prio});
    }
  }
  out.candidate_edges = static_cast<int>(cands.size());
  if (static_cast<int>(cands.size()) > std::max(o.max_graph_pairs, 0)) {
    std::stable_sort(cands.begin(), cands.end(),
                     [](const Cand& x, const Cand& y) { return x.prio < y.prio; });
    cands.resize(std::max(o.max_graph_pairs, 0));
  }
  return cands;
}

// The edge terms of L_graph (cosine similarity of u_hat, pulled together on positive edges,
// pushed below the margin on negative ones, weighted by the lower reliability) and their
// gradient into the nodes' g_graph.
void GraphTerms(const std::vector<int>& nodes, const std::vector<Cand>& cands,
                std::vector<NodeState>& ns, LossState& st, LossOutput& out) {
  const VisaOptions& o = st.o;
  auto weight = [&](const Cand& e) {
    return std::min(st.boxes[nodes[e.a]].target.r_graph, st.boxes[nodes[e.b]].target.r_graph);
  };
  double z = 0;
  for (const Cand& e : cands) z += weight(e);
  out.edge_weight = z;
  if (!(z > 0)) return;
  for (const Cand& e : cands) {
    NodeState& x = ns[e.a];
    NodeState& y = ns[e.b];
    double w = weight(e);
    double dot = 0;
    for (int a = 0; a < kA; ++a) dot += x.u_hat[a] * y.u_hat[a];
    double rho = dot / (x.norm * y.norm);
    double d_rho = 0;
    if (e.positive) {
      out.graph += w * (1 - rho) / z;
      d_rho = -w / z;
      ++out.positive_edges;
    } else {
      ++out.negative_edges;
      if (rho > o.margin) {
        out.graph += w * (rho - o.margin) / z;
        d_rho = w / z;
      }
    }
    out.edges.push_back({nodes[e.a], nodes[e.b], e.positive, e.jaccard, w, rho});
    if (d_rho == 0) continue;
    for (int a = 0; a < kA; ++a) {
      x.du[a] += d_rho * (y.u_hat[a] / (x.norm * y.norm) - rho * x.u_hat[a] / (x.norm * x.norm));
      y.du[a] += d_rho * (x.u_hat[a] / (x.norm * y.norm) - rho * y.u_hat[a] / (y.norm * y.norm));
    }
  }
  for (size_t n = 0; n < nodes.size(); ++n) {
    ClassVec dp = BackMatrix(ns[n].du, o.matrix);
    BackProjection(dp, ns[n].p, ns[n].s, o.lambda_graph, o, &st.work[nodes[n]].g_graph);
  }
}

// L_graph over the capped reliable nodes.
void GraphLoss(LossState& st, uint64_t frame_seed, LossOutput& out) {
  std::vector<int> nodes =
      Select(st.boxes, st.o.max_graph_boxes, [](const LossBox& b) { return b.target.graph; });
  out.graph_nodes = static_cast<int>(nodes.size());
  std::vector<NodeState> ns = GraphNodes(nodes, st, out);
  std::vector<Cand> cands = GraphEdges(nodes, st, frame_seed, out);
  GraphTerms(nodes, cands, ns, st, out);
}

// Back through the pooling and the softmax, in place: for row v,
// h = g_inst / n_inst + [v < n_graph] g_graph / n_graph,  dz_vk = p_vk (h_k - <h, p_v>).
void BackThroughSoftmax(LossState& st) {
  const int nc = st.nc;
  std::vector<double> h_inst(nc), h_both(nc);
  for (size_t i = 0; i < st.work.size(); ++i) {
    BoxWork& w = st.work[i];
    if (!w.used) continue;
    const LossBox& b = st.boxes[i];
    for (int k = 0; k < nc; ++k) {
      h_inst[k] = w.g_inst[k] / b.n_inst;
      h_both[k] = h_inst[k] + w.g_graph[k] / b.n_graph;
    }
    for (int v = 0; v < b.n_inst; ++v) {
      const double* h = v < b.n_graph ? h_both.data() : h_inst.data();
      double* pr = w.p + static_cast<size_t>(v) * nc;
      double dot = 0;
      for (int k = 0; k < nc; ++k) dot += h[k] * pr[k];
      for (int k = 0; k < nc; ++k) pr[k] = pr[k] * (h[k] - dot);
    }
  }
}

}  // namespace

namespace internal {

Status ComputeVisaLossesInPlace(std::span<const LossBox> boxes, std::span<double* const> buffers,
                                int num_classes, const VisaOptions& o, uint64_t frame_seed,
                                LossOutput* out_ptr) {
  VISA_RETURN_IF_ERROR(Validate(boxes, num_classes, o));
  if (buffers.size() != boxes.size()) return Status::Internal("one buffer per box expected");
  LossOutput& out = *out_ptr;
  out = LossOutput();
  out.boxes.resize(boxes.size());
  LossState st(boxes, buffers, num_classes, o);

  // Instance losses: one capped set of boxes serving L_tax and L_attr.
  const bool tax_on = o.use_tax, attr_on = o.use_attr;
  std::vector<int> inst = Select(boxes, o.max_instance_boxes, [&](const LossBox& b) {
    return (tax_on && b.target.tax) || (attr_on && b.target.attr);
  });
  std::vector<int> tax_set, attr_set;
  for (int i : inst) {
    if (tax_on && boxes[i].target.tax) tax_set.push_back(i);
    if (attr_on && boxes[i].target.attr) attr_set.push_back(i);
  }
  TaxLoss(tax_set, st, out);
  AttrLoss(attr_set, st, out);
  if (o.use_graph) GraphLoss(st, frame_seed, out);

  // u_hat of every used box, for inspection.
  for (size_t i = 0; i < boxes.size(); ++i) {
    if (!st.work[i].used) continue;
    double s = 0;
    ClassVec p = ProjectedProbs(st.work[i].pbar, o, &s);
    AttrVec off;
    AttributeProbs(p, o.matrix, &out.boxes[i].u_hat, &off);
  }

  out.total = (o.use_tax ? o.lambda_tax * out.tax : 0) +
              (o.use_attr ? o.lambda_attr * out.attr : 0) +
              (o.use_graph ? o.lambda_graph * out.graph : 0);
  BackThroughSoftmax(st);
  return Status::Ok();
}

}  // namespace internal

void MarkCapped(const BoxLossInfo& info, LossReasons* why) {
  const bool in[3] = {info.in_tax, info.in_attr, info.in_graph};
  for (int k = 0; k < 3; ++k) {
    if ((*why)[k] == SkipReason::kUsed && !in[k]) (*why)[k] = SkipReason::kCapped;
  }
}

StatusOr<LossOutput> ComputeVisaLosses(std::span<const LossBox> boxes, int num_classes,
                                       const VisaOptions& o, uint64_t frame_seed) {
  VISA_RETURN_IF_ERROR(Validate(boxes, num_classes, o));
  std::vector<std::vector<double>> grads(boxes.size());
  std::vector<double*> buffers(boxes.size());
  for (size_t i = 0; i < boxes.size(); ++i) {
    grads[i].assign(boxes[i].logits,
                    boxes[i].logits + static_cast<size_t>(boxes[i].n_inst) * num_classes);
    buffers[i] = grads[i].data();
  }
  LossOutput out;
  VISA_RETURN_IF_ERROR(
      internal::ComputeVisaLossesInPlace(boxes, buffers, num_classes, o, frame_seed, &out));
  for (size_t i = 0; i < boxes.size(); ++i) {
    const BoxLossInfo& b = out.boxes[i];
    if (!(b.in_tax || b.in_attr || b.in_graph)) grads[i].clear();
  }
  out.grads = std::move(grads);
  return out;
}

}  // namespace visa::trainer
