// Every hyperparameter, threshold, cap and ablation switch of VISA (paper, Sections 2-3 and
// Appendix "Voxel grounding and filtering", "Training losses"). The defaults are the paper's.
//
//   VisaOptions o;                        // full VISA
//   o.use_graph = false;                  // Table 2a: Tax. + Attr.
//   o.reliability_filtering = false;      // Table 5: w/o reliability filtering
//   o.prior = Prior::kGtClassAttributes;  // Table 2b: + GT class attributes
//
// Each switch changes exactly what it names (trainer/visa_losses_test.cc checks this):
//   use_tax / use_attr / use_graph   the loss is computed (else 0, no boxes, no gradient)
//   reliability_weighting = false    w_i = 1 in L_tax, r_i = 1 in L_attr, w_ij = 1 in L_graph
//   reliability_filtering = false    the q >= tau_q and r >= tau_r filters are not applied
//   track_broadcast = false          an instance's audit applies only in the frame of its crop
//   label_filter                     kSameClass (paper) / kOccupied (any non-free label) /
//                                    kNone (every voxel in the box: "w/o voxel-label filtering")
//   jitter_boxes = true              boxes perturbed before grounding (scales below)
//   prior                            a non-VLM prior replaces the audits (trainer/priors.h)
//
// Thread safety: plain value.
#ifndef VISA_TRAINER_VISA_OPTIONS_H_
#define VISA_TRAINER_VISA_OPTIONS_H_

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

#include "core/taxonomy.h"

namespace visa::trainer {

enum class LabelFilter : uint8_t { kSameClass = 0, kOccupied, kNone };

// What supplies the teacher signal of each box.
enum class Prior : uint8_t {
  kVlmAudits = 0,          // VISA: the matched VLM audit
  kHandCraftedNeighbours,  // Table 2b: hand-crafted class neighbours
  kGtClassAttributes,      // Table 2b: ground-truth class attributes
  kDatasetConfusion,       // Table 2b: dataset confusion prior (computed from the bank)
  kRandomConfusion,        // Table 2b: random confusion prior
};

std::string_view LabelFilterName(LabelFilter f);  // "same_class", "occupied", "none"
std::optional<LabelFilter> LabelFilterFromName(std::string_view name);
// "vlm_audits", "hand_crafted_neighbours", "gt_class_attributes", "dataset_confusion",
// "random_confusion".
std::string_view PriorName(Prior p);
std::optional<Prior> PriorFromName(std::string_view name);

enum class AttributeProjection : uint8_t { kNormalized = 0, kRaw };
std::string_view AttributeProjectionName(AttributeProjection p);  // "normalized", "raw"
std::optional<AttributeProjection> AttributeProjectionFromName(std::string_view name);

struct VisaOptions {
  // The three losses and their weights.
  bool use_tax = true;
  bool use_attr = true;
  bool use_graph = true;
  double lambda_tax = 0.03;
  double lambda_attr = 0.02;
  double lambda_graph = 0.005;

  // Taxonomy: t = (1 - alpha) onehot(y) + alpha s; w = r * max(q, q_weight_floor).
  double alpha = 0.20;
  double q_weight_floor = 0.25;
  // Filters: taxonomy needs q >= tau_q and r >= tau_r; attributes and graph need r >= tau_r.
  double tau_q = 0.20;
  double tau_r = 0.20;
  bool reliability_filtering = true;
  bool reliability_weighting = true;

  // Graph: positive if Jaccard >= jaccard_pos or compatible; negative if Jaccard <= jaccard_neg
  // and not compatible; hinge margin on the negative edges.
  double jaccard_pos = 0.50;
  double jaccard_neg = 0.05;
  double margin = 0.20;
  int max_graph_pairs = 512;

  // Grounding and caps.
  double box_scale = 1.05;
  int min_voxels = 4;
  int max_instance_boxes = 80;     // per frame, taxonomy and attribute losses
  int max_graph_boxes = 60;        // per frame, graph loss
  int max_instance_voxels = 4096;  // per box, taxonomy and attribute losses
  int max_graph_voxels = 2048;     // per box, graph loss
  LabelFilter label_filter = LabelFilter::kSameClass;
  bool track_broadcast = true;

  // Jittered boxes (Table 4): center += N(0, t) per axis, yaw += N(0, yaw), each side *=
  // (1 + N(0, scale)); drawn from the seed and the box's audit key.
  bool jitter_boxes = false;
  double jitter_translation_m = 0.20;
  double jitter_yaw_rad = 0.05;
  double jitter_scale = 0.05;

  // Non-VLM priors (trainer/priors.h).
  Prior prior = Prior::kVlmAudits;
  double neighbour_mass = 0.40;  // hand-crafted neighbours: mass spread over the neighbours

  // Every sampled choice (voxel caps, box caps, edge cap, jitter, random prior) derives from
  // this seed, the frame and the box keys: the same inputs give the same samples.
  uint64_t seed = 0;

  // The logit channel of each object class (default: its occupancy label, 1..10, for the 18
  // occupancy values; a model with other channels maps them here).
  std::array<int, kNumObjectClasses> object_channels = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
  // The class->attribute matrix M.
  AttributeMatrix matrix = DefaultAttributeMatrix();
  // How the pooled prediction is projected through M into u_hat = p^T M (L_attr and L_graph).
  // kNormalized (default): p is the pooled softmax over the 10 object channels renormalized to
  // sum to 1, the paper's "pooled object-class probability distribution", so u_hat does not
  // shrink when a box's voxels lean to stuff classes. kRaw: p is the pooled softmax of the
  // object channels as it is (summing to at most 1), u_hat = p^T M and its complement 1 -
  // u_hat; the other reading of the paper, kept for the ablation.
  AttributeProjection attribute_projection = AttributeProjection::kNormalized;
};

}  // namespace visa::trainer

#endif  // VISA_TRAINER_VISA_OPTIONS_H_
