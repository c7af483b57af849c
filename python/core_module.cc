// visa._core: the pybind11 extension behind the `visa` Python package. Everything here is a
// thin binding over the C++ trainer (trainer/visa_frame.h and friends), the audit sources
// (python/py_audit_source.h) and the two-pass gathered path (python/gathered_frame.h); the
// Python side (visa/torch.py) only gathers and scatters tensors.
//
// The value types (Grid, Options, Box, Frame) are bound in python/core_types.cc.
//
// Errors: a visa::Status that is not OK becomes the visa.Error subclass of its code
// (python/core_types.h: InvalidArgument, NotFound, Unauthenticated, Unavailable, ...; each also
// the builtin ValueError, KeyError, PermissionError or ConnectionError), with the status
// message; frames_from_nuscenes raises FileNotFoundError for a missing dataroot or table. The
// heavy calls, and every call that may wait for a server, release the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <filesystem>
#include <limits>
#include <memory>
#include <string>

#include "core/record_json.h"
#include "core/view_key.h"
#include "nuscenes/dataset.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "python/core_types.h"
#include "python/gathered_frame.h"
#include "python/numpy_arrays.h"
#include "python/py_audit_source.h"
#include "tracks/tracked_dataset.h"
#include "trainer/box_usage.h"
#include "trainer/grid.h"
#include "trainer/grounding.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/priors.h"

namespace py = pybind11;

namespace visa::python {
namespace {

using trainer::Frame;
using trainer::FrameBox;
using trainer::GridSpec;
using trainer::VisaOptions;

const GridSpec& GridByName(const std::string& name) {
  if (name == "occ3d") return trainer::Occ3dGrid();
  if (name == "surroundocc") return trainer::SurroundOccGrid();
  throw py::value_error("grid '" + name + "': expected 'occ3d' or 'surroundocc'");
}

std::span<const uint8_t> Labels(const py::array_t<uint8_t, py::array::c_style>& labels,
                                const GridSpec& grid) {
  if (labels.size() != grid.VoxelCount()) {
    throw py::value_error("labels: " + std::to_string(labels.size()) + " values for the " +
                          std::string(grid.name) + " grid of " + std::to_string(grid.VoxelCount()) +
                          " voxels");
  }
  return {labels.data(), static_cast<size_t>(labels.size())};
}

// The frames of a nuScenes split (see visa.frames_from_nuscenes), as a dict sample token ->
// Frame in scene order. The GIL is released while the tables load.
py::dict FramesFromNuscenes(const std::string& dataroot, const std::string& version,
                            const std::optional<std::string>& split, const std::string& grid,
                            const std::optional<std::string>& tracks) {
  const GridSpec& g = GridByName(grid);
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dataroot, ec)) {
    RaiseAs(PyExc_FileNotFoundError, "dataroot '" + dataroot +
                                         "': no such directory (the directory holding " + version +
                                         "/, samples/, sweeps/)");
  }
  if (!fs::is_directory(fs::path(dataroot) / version, ec)) {
    // The table directories that are there (those holding sample.json), as the fix to offer.
    std::vector<std::string> present;
    for (const fs::directory_entry& e : fs::directory_iterator(dataroot, ec)) {
      if (fs::is_regular_file(e.path() / "sample.json", ec)) {
        present.push_back(e.path().filename().string());
      }
    }
    std::sort(present.begin(), present.end());
    std::string fix = "pass version= the name of the directory that holds sample.json";
    if (present.size() == 1) fix = "pass version='" + present[0] + "', the tables found there";
    if (present.size() > 1) {
      fix = "pass version= one of the table directories found there:";
      for (const std::string& p : present) fix += " '" + p + "'";
    }
    RaiseAs(PyExc_FileNotFoundError,
            "dataroot '" + dataroot + "' has no " + version + "/ table directory (" + fix + ")");
  }
  nuscenes::LoadOptions lo(dataroot, version);
  if (split) {
    StatusOr<std::vector<std::string>> scenes = nuscenes::SplitScenes(*split, version);
    // The message names the split already ("unknown split 'training' ...").
    if (!scenes.ok()) throw py::value_error(scenes.status().message());
    lo.scene_names = *std::move(scenes);
    lo.skip_missing_scenes = true;  // a split over a partial dataset: the scenes that are there
  }
  StatusOr<std::unique_ptr<nuscenes::Dataset>> ds = [&] {
    py::gil_scoped_release release;
    return nuscenes::LoadDataset(lo);
  }();
  if (!ds.ok() && ds.status().code() == StatusCode::kNotFound) {
    RaiseAs(PyExc_FileNotFoundError, ds.status().message());
  }
  const std::unique_ptr<nuscenes::Dataset> tables = Unwrap(std::move(ds));
  if (split && tables->scenes().empty()) {
    throw py::value_error("split '" + *split + "': none of its " +
                          std::to_string(lo.scene_names->size()) + " scenes is in " + dataroot +
                          "/" + version + " (split=None takes every scene)");
  }
  // tracks=: a tracking file's boxes in place of the annotations (tracks/tracked_dataset.h).
  std::unique_ptr<nuscenes::Dataset> tracked;
  if (tracks) {
    StatusOr<std::unique_ptr<nuscenes::Dataset>> t = [&] {
      py::gil_scoped_release release;
      return tracks::ReadTrackedDataset(*tracks, *tables);
    }();
    if (!t.ok() && t.status().code() == StatusCode::kNotFound) {
      RaiseAs(PyExc_FileNotFoundError, "tracks: " + t.status().message());
    }
    tracked = Unwrap(std::move(t));
  }
  const nuscenes::Dataset& d = tracked ? *tracked : *tables;
  py::dict out;
  for (const nuscenes::Scene& scene : d.scenes()) {
    for (int s : scene.samples) {
      Frame f = Unwrap(trainer::FrameFromSample(d, s, g.frame));
      std::string token = f.sample_token;
      out[py::str(token)] = py::cast(std::move(f));
    }
  }
  return out;
}

py::dict BoxReport(const trainer::FrameBoxReport& b) {
  py::dict d;
  d["audit_key"] = b.audit_key;
  d["audited"] = b.audited;
  d["matched"] = b.matched;
  d["n_inst"] = b.n_inst;
  d["n_graph"] = b.n_graph;
  d["in_tax"] = b.loss.in_tax;
  d["in_attr"] = b.loss.in_attr;
  d["in_graph"] = b.loss.in_graph;
  d["tax_term"] = b.loss.tax_term;
  d["attr_term"] = b.loss.attr_term;
  d["u_hat"] = std::vector<double>(b.loss.u_hat.begin(), b.loss.u_hat.end());
  py::dict not_used;  // {"tax": "few_voxels", ...}: each loss that did not use the box, and why
  for (int k = 0; k < 3; ++k) {
    if (b.why[k] != trainer::SkipReason::kUsed) {
      not_used[py::str(std::string(trainer::kLossNames[k]))] =
          std::string(trainer::SkipReasonName(b.why[k]));
    }
  }
  d["not_used"] = not_used;
  d["outside_grid"] = b.outside_grid;
  return d;
}

py::dict ResultDict(trainer::FrameResult&& r) {
  py::dict d;
  const trainer::LossOutput& l = r.losses;
  d["tax"] = l.tax;
  d["attr"] = l.attr;
  d["graph"] = l.graph;
  d["total"] = l.total;
  py::dict counts;
  counts["tax_boxes"] = l.tax_boxes;
  counts["attr_boxes"] = l.attr_boxes;
  counts["graph_nodes"] = l.graph_nodes;
  counts["positive_edges"] = l.positive_edges;
  counts["negative_edges"] = l.negative_edges;
  counts["candidate_edges"] = l.candidate_edges;
  counts["edge_weight"] = l.edge_weight;
  d["counts"] = counts;
  const int nc = r.grad.num_classes;
  const py::ssize_t n = static_cast<py::ssize_t>(r.grad.voxels.size());
  // The arrays take the vectors over (no copy: fresh memory costs page faults, which on a
  // loaded machine cost more than the losses).
  d["voxels"] = VectorToArray(std::move(r.grad.voxels), {n});
  d["grad"] = VectorToArray(std::move(r.grad.values), {n, static_cast<py::ssize_t>(nc)});
  py::list boxes;
  for (const auto& b : r.boxes) boxes.append(BoxReport(b));
  d["boxes"] = boxes;
  d["usage"] = r.usage;
  return d;
}

const trainer::DatasetConfusionPrior* PriorOrNull(
    const std::optional<trainer::DatasetConfusionPrior>& p) {
  return p ? &*p : nullptr;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "The C++ core of the visa package (VISA losses, grounding, audit sources).";
  BindTypes(m);

  m.def(
      "class_of_category",
      [](const std::string& category) -> std::optional<std::string> {
        std::optional<ObjectClass> c = nuscenes::ClassOfCategory(category);
        if (!c) return std::nullopt;
        return std::string(ObjectClassName(*c));
      },
      py::arg("category_name"),
      "The object class of a nuScenes category ('vehicle.bus.rigid' -> 'bus'), or None for "
      "the categories VISA does not audit (the devkit's detection mapping).");
  m.def(
      "instance_key",
      [](const std::string& audit_key) { return std::string(InstanceKeyOfKey(audit_key)); },
      py::arg("audit_key"),
      "The instance's key of an audit key: the key without its view suffix ('X#v2' -> 'X'; "
      "core/view_key.h); any other key as it is.");
  m.def("frames_from_nuscenes", &FramesFromNuscenes, py::arg("dataroot"),
        py::arg("version") = "v1.0-trainval", py::arg("split") = "train", py::arg("grid") = "occ3d",
        py::arg("tracks") = py::none(),
        "The training frames of a nuScenes split (see visa.frames_from_nuscenes).");
  m.def("grid", &GridByName, py::return_value_policy::reference, py::arg("name"),
        "The grid spec by name: 'occ3d' (OccWorld) or 'surroundocc' (GaussianWorld).");

  py::class_<trainer::DatasetConfusionPrior>(m, "DatasetPrior");

  py::class_<trainer::BoxUsage>(m, "BoxUsage")
      .def(py::init<>())
      .def("merge", &trainer::BoxUsage::Merge, py::arg("other"))
      .def_readonly("boxes", &trainer::BoxUsage::boxes)
      .def_readonly("used", &trainer::BoxUsage::used)
      .def_readonly("outside_grid", &trainer::BoxUsage::outside_grid)
      .def_property_readonly("not_used", [](const trainer::BoxUsage& u) {
        py::dict d;  // reason name -> boxes no loss used, for that (primary) reason
        for (int i = 0; i < trainer::kNumSkipReasons; ++i) {
          if (u.unused[i] > 0) {
            d[py::str(std::string(trainer::SkipReasonName(static_cast<trainer::SkipReason>(i))))] =
                u.unused[i];
          }
        }
        return d;
      });
  py::class_<trainer::UsageMonitor>(m, "UsageMonitor")
      .def(py::init<const GridSpec&, int, double>(), py::arg("grid"), py::arg("every_calls"),
           py::arg("low_share"), py::keep_alive<1, 2>())
      .def("observe", &trainer::UsageMonitor::Observe, py::arg("usage"),
           "The warnings of one call's box usage (see trainer/box_usage.h).");

  py::class_<PyAuditSource>(m, "AuditSource")
      .def_static(
          "from_jsonl", [](const std::string& p) { return Unwrap(PyAuditSource::FromJsonl(p)); },
          py::arg("path"))
      .def_static(
          "from_bank",
          [](const std::string& d, double miss_lifetime_s) {
            return Unwrap(PyAuditSource::FromBank(d, miss_lifetime_s));
          },
          py::arg("dir"), py::arg("miss_lifetime_s") = kDefaultMissLifetimeS)
      .def_static(
          "from_server",
          [](const std::string& address, const std::string& token, const std::string& token_file,
             double timeout_s, const std::string& tls_ca, const std::string& tls_cert,
             const std::string& tls_key, const std::string& tls_server_name, bool check,
             const std::string& view, double retry_timeout_s, double miss_lifetime_s) {
            ServerOptions o;
            o.address = address;
            o.token = token;
            o.token_file = token_file;
            o.timeout_s = timeout_s;
            o.tls_ca_file = tls_ca;
            o.tls_cert_file = tls_cert;
            o.tls_key_file = tls_key;
            o.tls_server_name = tls_server_name;
            o.check = check;
            o.view = view;
            o.retry_timeout_s = retry_timeout_s;
            o.miss_lifetime_s = miss_lifetime_s;
            StatusOr<std::unique_ptr<PyAuditSource>> s = [&] {
              py::gil_scoped_release release;
              return PyAuditSource::FromServer(o);
            }();
            return Unwrap(std::move(s));
          },
          py::arg("address"), py::arg("token") = "", py::arg("token_file") = "",
          py::arg("timeout_s") = 30.0, py::arg("tls_ca") = "", py::arg("tls_cert") = "",
          py::arg("tls_key") = "", py::arg("tls_server_name") = "", py::arg("check") = true,
          py::arg("view") = "full", py::arg("retry_timeout_s") = 120.0,
          py::arg("miss_lifetime_s") = kDefaultMissLifetimeS)
      .def_static(
          "from_json_records",
          [](const std::vector<std::string>& lines) {
            std::vector<AuditRecord> records;
            for (size_t i = 0; i < lines.size(); ++i) {
              StatusOr<AuditRecord> r = AuditRecordFromJsonLine(lines[i]);
              if (!r.ok()) {
                Raise(Status::InvalidArgument("records[" + std::to_string(i) +
                                              "]: " + r.status().message()));
              }
              records.push_back(*std::move(r));
            }
            return PyAuditSource::FromRecords(std::move(records));
          },
          py::arg("lines"))
      .def(
          "fetch",
          [](PyAuditSource& s, const std::vector<std::string>& keys) {
            std::vector<std::string> missing;
            Status st = [&] {
              py::gil_scoped_release release;
              return s.Fetch(keys, &missing);
            }();
            if (!st.ok()) Raise(st);
            return missing;
          },
          py::arg("keys"), "Fetches the keys' records; returns the keys without an audit.")
      .def(
          "prefetch_async",
          [](PyAuditSource& s, std::vector<std::string> keys) { s.PrefetchAsync(std::move(keys)); },
          py::arg("keys"))
      .def("refresh", &PyAuditSource::Refresh, py::arg("records") = false,
           "Drops the cached misses (with records=True every cached record too).")
      .def("wait_for_prefetches",
           [](PyAuditSource& s) {
             py::gil_scoped_release release;
             s.WaitForPrefetches();
           })
      .def(
          "get",
          [](PyAuditSource& s, const std::string& key) -> std::optional<std::string> {
            Status st = [&] {
              py::gil_scoped_release release;
              return s.Fetch({key});
            }();
            if (!st.ok()) Raise(st);
            const AuditRecord* r = s.Lookup()(key);
            if (r == nullptr) return std::nullopt;
            return AuditRecordToJsonLine(*r);
          },
          py::arg("key"))
      .def("stats",
           [](const PyAuditSource& s) {
             fetch::FetcherStats st = s.stats();
             py::dict d;
             d["cache_hits"] = st.hits;
             d["cache_misses"] = st.misses;
             d["source_calls"] = st.source_calls;
             d["prefetched_keys"] = st.prefetched_keys;
             d["evictions"] = st.evictions;
             d["expired"] = st.expired;
             return d;
           })
      .def(
          "dataset_prior",
          [](PyAuditSource& s, const VisaOptions& o) {
            return trainer::BuildDatasetConfusionPrior(Unwrap(s.AllRecords()), o);
          },
          py::arg("options"))
      .def_property_readonly("origin", &PyAuditSource::origin)
      .def_property_readonly("kind", &PyAuditSource::kind)
      .def_property_readonly("size", &PyAuditSource::size);

  m.def(
      "touched_voxels",
      [](const Frame& f, const GridSpec& g, const py::array_t<uint8_t, py::array::c_style>& labels,
         int num_classes, const PyAuditSource& audits, const VisaOptions& o,
         const std::optional<trainer::DatasetConfusionPrior>& prior) {
        std::span<const uint8_t> l = Labels(labels, g);
        StatusOr<std::vector<int64_t>> v = [&] {
          py::gil_scoped_release release;
          return TouchedVoxels(f, g, l, num_classes, audits.Lookup(), o, PriorOrNull(prior));
        }();
        std::vector<int64_t> voxels = Unwrap(std::move(v));
        const py::ssize_t n = static_cast<py::ssize_t>(voxels.size());
        return VectorToArray(std::move(voxels), {n});
      },
      py::arg("frame"), py::arg("grid"), py::arg("labels"), py::arg("num_classes"),
      py::arg("audits"), py::arg("options"), py::arg("prior") = py::none(),
      "The flat voxel indices whose logits the frame's losses read (first-touch order).");

  m.def(
      "frame_from_rows",
      [](const Frame& f, const GridSpec& g, const py::array_t<uint8_t, py::array::c_style>& labels,
         const py::array_t<int64_t, py::array::c_style | py::array::forcecast>& voxels,
         const py::array_t<double, py::array::c_style | py::array::forcecast>& rows,
         const PyAuditSource& audits, const VisaOptions& o,
         const std::optional<trainer::DatasetConfusionPrior>& prior) {
        std::span<const uint8_t> l = Labels(labels, g);
        if (rows.ndim() != 2 || rows.shape(0) != voxels.size()) {
          throw py::value_error("rows: expected shape (" + std::to_string(voxels.size()) +
                                ", num_classes)");
        }
        StatusOr<trainer::FrameResult> r = [&] {
          py::gil_scoped_release release;
          return FrameFromRows(f, g, l, {voxels.data(), static_cast<size_t>(voxels.size())},
                               rows.data(), static_cast<int>(rows.shape(1)), audits.Lookup(), o,
                               PriorOrNull(prior));
        }();
        return ResultDict(Unwrap(std::move(r)));
      },
      py::arg("frame"), py::arg("grid"), py::arg("labels"), py::arg("voxels"), py::arg("rows"),
      py::arg("audits"), py::arg("options"), py::arg("prior") = py::none(),
      "The frame's losses, per-box report and sparse gradient from the gathered rows.");

  m.def(
      "frame_from_logits",
      [](const Frame& f, const GridSpec& g, const py::array_t<uint8_t, py::array::c_style>& labels,
         const py::array& logits, const PyAuditSource& audits, const VisaOptions& o,
         const std::optional<trainer::DatasetConfusionPrior>& prior) {
        std::span<const uint8_t> l = Labels(labels, g);
        const trainer::LogitsView view = InPlaceView(logits, g);
        trainer::FrameResult r;
        r.grad.voxels = TakePooled<int64_t>();
        r.grad.values = TakePooled<double>();
        Status st = [&] {
          py::gil_scoped_release release;
          return trainer::ComputeVisaFrameInto(f, g, l, view, audits.Lookup(), o,
                                               PriorOrNull(prior), /*gradient_values=*/true, &r);
        }();
        if (!st.ok()) Raise(st);
        return ResultDict(std::move(r));
      },
      py::arg("frame"), py::arg("grid"), py::arg("labels"), py::arg("logits"), py::arg("audits"),
      py::arg("options"), py::arg("prior") = py::none(),
      "The frame's losses, per-box report and sparse gradient in one pass, reading `logits` "
      "(voxels, classes), float32 or float64, any strides, where they are (no copy).");

  m.def(
      "matched_voxels",
      [](const GridSpec& g, const py::array_t<uint8_t, py::array::c_style>& labels,
         const FrameBox& box, const VisaOptions& o) {
        VisaOptions uncapped = o;
        uncapped.max_instance_voxels = uncapped.max_graph_voxels = std::numeric_limits<int>::max();
        trainer::GroundedBox gb =
            trainer::GroundBox(g, Labels(labels, g), box.box, box.cls, uncapped, 0);
        py::array_t<int64_t> out(static_cast<py::ssize_t>(gb.voxels.size()));
        std::copy(gb.voxels.begin(), gb.voxels.end(), out.mutable_data());
        return out;
      },
      py::arg("grid"), py::arg("labels"), py::arg("box"), py::arg("options"),
      "Every voxel matched to the box (in the enlarged box and of its class), ascending, before "
      "the caps; empty when fewer than min_voxels match.");
}

}  // namespace visa::python
