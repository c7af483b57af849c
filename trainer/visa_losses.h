// The three VISA losses over the pooled softmax of each box's matched voxels, and their exact
// gradient with respect to every gathered logit (paper, Section 3 and Appendix "Training
// losses"). This is the framework-free core: grounding and gathering are done by the caller
// (trainer/visa_frame.h for dense logits, `visa loss` for a JSON frame).
//
// Definitions (C logit channels, 10 object classes, A = 10 attributes, ch(c) the channel of
// object class c):
//   p_v     = softmax(z_v) over all C channels
//   pbar    = mean of p_v over the box's instance voxels (its first n_inst rows); pbar_g the
//             same over its graph voxels (its first n_graph rows, a prefix of the former)
//   L_tax   = 1/|I_tax| sum_i w_i * (-sum_c t_ic log pbar_i,ch(c)),
//             t_i = (1 - alpha) onehot(y_i) + alpha s_i
//   p_obj   = pbar restricted to the 10 object channels and renormalized to sum 1: the
//             object-class distribution given that the voxel is an object (so that u_hat is a
//             probability per attribute whatever mass the model puts on stuff and free)
//   u_hat   = p_obj^T M;  BCE = -1/A sum_a [u_a log u_hat_a + (1-u_a) log(1-u_hat_a)], with
//             1-u_hat_a computed as p_obj^T (1-M) (exact, no cancellation)
//   L_attr  = 1/|I_attr| sum_i r_i BCE(u_hat_i, u_i)
//   L_graph = 1/Z [sum_E+ w_ij (1 - rho_ij) + sum_E- w_ij max(0, rho_ij - m)],
//             rho_ij = cos(u_hat_i, u_hat_j) from pbar_g, w_ij = min(r_i, r_j), Z = sum w_ij
//             over the edges used (L_graph = 0 without edges); relu'(0) taken as 0
//   total   = lambda_tax L_tax + lambda_attr L_attr + lambda_graph L_graph
// Box caps: the boxes eligible for L_tax or L_attr are ranked by `priority` and at most
// max_instance_boxes are kept (one set serving both losses); graph nodes likewise with
// max_graph_boxes. Valid edges (positive or negative) beyond max_graph_pairs are sampled
// without replacement by a priority drawn from the frame seed and the two box priorities.
//
// Errors: INVALID_ARGUMENT for a channel layout that does not fit num_classes, or rows that
// do not satisfy 0 < n_graph <= n_inst. Thread safety: pure function.
#ifndef VISA_TRAINER_VISA_LOSSES_H_
#define VISA_TRAINER_VISA_LOSSES_H_

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/status.h"
#include "trainer/box_target.h"
#include "trainer/skip_reason.h"
#include "trainer/visa_options.h"

namespace visa::trainer {

struct LossBox {
  BoxTarget target;
  const double* logits = nullptr;  // n_inst rows of num_classes logits, row-major
  int n_inst = 0;                  // instance voxels (rows)
  int n_graph = 0;                 // graph voxels: rows [0, n_graph)
  uint64_t priority = 0;           // box-cap order (lower kept first)
};

struct BoxLossInfo {
  bool in_tax = false, in_attr = false, in_graph = false;
  double tax_term = 0;                         // -sum_c t_c log pbar_c (before w and 1/|I|)
  double attr_term = 0;                        // BCE (before r and 1/|I|)
  std::array<double, kNumAttributes> u_hat{};  // from the instance voxels
};

// Sets kCapped for each loss whose reason is still kUsed but that did not use the box.
void MarkCapped(const BoxLossInfo& info, LossReasons* why);

struct GraphEdge {
  int i = 0, j = 0;  // box indices
  bool positive = false;
  double jaccard = 0, weight = 0, rho = 0;
};

struct LossOutput {
  double tax = 0, attr = 0, graph = 0, total = 0;
  int tax_boxes = 0, attr_boxes = 0, graph_nodes = 0;
  int positive_edges = 0, negative_edges = 0;
  int candidate_edges = 0;  // valid edges before the pair cap
  double edge_weight = 0;   // Z
  std::vector<BoxLossInfo> boxes;
  std::vector<GraphEdge> edges;
  // Per box: d(total)/d(logit), n_inst x num_classes; empty for a box no loss used.
  std::vector<std::vector<double>> grads;
};

StatusOr<LossOutput> ComputeVisaLosses(std::span<const LossBox> boxes, int num_classes,
                                       const VisaOptions& o, uint64_t frame_seed);

namespace internal {
// The same without copies: buffers[i] holds box i's n_inst x num_classes logits on entry and
// d(total)/d(logit) on return when the box is in some loss (else its softmax). `boxes[i].logits`
// is not read. out->grads stays empty. Used by the dense frame path.
Status ComputeVisaLossesInPlace(std::span<const LossBox> boxes, std::span<double* const> buffers,
                                int num_classes, const VisaOptions& o, uint64_t frame_seed,
                                LossOutput* out);
}  // namespace internal

}  // namespace visa::trainer

#endif  // VISA_TRAINER_VISA_LOSSES_H_
