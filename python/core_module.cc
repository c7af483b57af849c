// visa._core: the pybind11 extension behind the `visa` Python package. Everything here is a
// thin binding over the C++ trainer (trainer/visa_frame.h and friends), the audit sources
// (python/py_audit_source.h) and the two-pass gathered path (python/gathered_frame.h); the
// Python side (visa/torch.py) only gathers and scatters tensors.
//
// Errors: a visa::Status that is not OK becomes ValueError (INVALID_ARGUMENT,
// FAILED_PRECONDITION), KeyError (NOT_FOUND), PermissionError (UNAUTHENTICATED,
// PERMISSION_DENIED), ConnectionError (UNAVAILABLE, DEADLINE_EXCEEDED) or RuntimeError
// (anything else, the code's name first), with the status message; frames_from_nuscenes raises
// FileNotFoundError for a missing dataroot or table. The heavy calls, and every
// call that may wait for a server, release the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Geometry>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include <filesystem>
#include <iomanip>
#include <sstream>

#include "core/record_json.h"
#include "core/suggest.h"
#include "core/view_key.h"
#include "nuscenes/dataset.h"
#include "nuscenes/reader.h"
#include "nuscenes/splits.h"
#include "python/gathered_frame.h"
#include "python/numpy_arrays.h"
#include "python/py_audit_source.h"
#include "trainer/box_usage.h"
#include "trainer/grid.h"
#include "trainer/grounding.h"
#include "trainer/nuscenes_frames.h"
#include "trainer/priors.h"
#include "trainer/visa_options_json.h"

namespace py = pybind11;

namespace visa::python {
namespace {

using trainer::Frame;
using trainer::FrameBox;
using trainer::GridSpec;
using trainer::VisaOptions;

[[noreturn]] void RaiseAs(PyObject* type, const std::string& message) {
  PyErr_SetString(type, message.c_str());
  throw py::error_already_set();
}

[[noreturn]] void Raise(const Status& s) {
  switch (s.code()) {
    case StatusCode::kInvalidArgument:
    case StatusCode::kFailedPrecondition:
      throw py::value_error(s.message());
    case StatusCode::kNotFound:
      throw py::key_error(s.message());
    case StatusCode::kUnauthenticated:
    case StatusCode::kPermissionDenied:
      RaiseAs(PyExc_PermissionError, s.message());
    case StatusCode::kUnavailable:
    case StatusCode::kDeadlineExceeded:
      RaiseAs(PyExc_ConnectionError, s.message());
    default:
      throw std::runtime_error(s.ToString());
  }
}

template <typename T>
T Unwrap(StatusOr<T> s) {
  if (!s.ok()) Raise(s.status());
  return *std::move(s);
}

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

FrameBox MakeBox(const std::string& instance_token, int box_index, const std::string& cls,
                 const std::array<double, 3>& center, const std::array<double, 3>& size, double yaw,
                 const std::optional<std::array<double, 4>>& rotation) {
  FrameBox b;
  b.instance_token = instance_token;
  b.box_index = box_index;
  std::optional<ObjectClass> c = ObjectClassFromName(cls);
  if (!c) throw py::value_error("box class " + UnknownClassMessage(cls));
  b.cls = *c;
  b.box.center = Eigen::Vector3d(center[0], center[1], center[2]);
  b.box.size = Eigen::Vector3d(size[0], size[1], size[2]);
  if (!(b.box.size.array() > 0).all() || !b.box.size.allFinite() || !b.box.center.allFinite()) {
    throw py::value_error("box " + std::to_string(box_index) +
                          ": center must be finite and size (w, l, h) positive");
  }
  if (rotation) {
    const auto& q = *rotation;
    Eigen::Quaterniond r(q[0], q[1], q[2], q[3]);
    if (!(r.norm() > 0)) throw py::value_error("box rotation: a zero quaternion");
    b.box.rotation = r.normalized();
  } else {
    b.box.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
  }
  return b;
}

std::string Fixed(double v) {
  std::ostringstream o;
  o << std::fixed << std::setprecision(2) << v;
  return o.str();
}

std::string Triple(const Eigen::Vector3d& v) {
  return "(" + Fixed(v.x()) + ", " + Fixed(v.y()) + ", " + Fixed(v.z()) + ")";
}

std::string PyQuote(const std::string& s) { return py::repr(py::str(s)).cast<std::string>(); }

// Box(cls='bus', instance_token='6dd2...', box_index=0, center=(10.00, 0.00, 1.70),
//     size=(2.90, 11.00, 3.40), yaw=0.00): the yaw is the heading about z (the box's x axis
// projected on the ground plane), what a reader checks first.
std::string BoxRepr(const FrameBox& b) {
  const Eigen::Vector3d x = b.box.rotation * Eigen::Vector3d::UnitX();
  return "Box(cls=" + PyQuote(std::string(ObjectClassName(b.cls))) +
         ", instance_token=" + PyQuote(b.instance_token) +
         ", box_index=" + std::to_string(b.box_index) + ", center=" + Triple(b.box.center) +
         ", size=" + Triple(b.box.size) + ", yaw=" + Fixed(std::atan2(x.y(), x.x())) + ")";
}

// Frame(sample_token='...', scene_token='...', frame_index=3, boxes=4: 3 car, 1 bus)
std::string FrameRepr(const Frame& f) {
  std::array<int, kNumObjectClasses> n{};
  for (const FrameBox& b : f.boxes) ++n[static_cast<int>(b.cls)];
  std::string classes;
  for (int i = 0; i < kNumObjectClasses; ++i) {
    if (n[i] == 0) continue;
    classes += (classes.empty() ? ": " : ", ") + std::to_string(n[i]) + " " +
               std::string(ObjectClassName(static_cast<ObjectClass>(i)));
  }
  return "Frame(sample_token=" + PyQuote(f.sample_token) +
         ", scene_token=" + PyQuote(f.scene_token) +
         ", frame_index=" + std::to_string(f.frame_index) +
         ", boxes=" + std::to_string(f.boxes.size()) + classes + ")";
}

// The frames of a nuScenes split (see visa.frames_from_nuscenes), as a dict sample token ->
// Frame in scene order. The GIL is released while the tables load.
py::dict FramesFromNuscenes(const std::string& dataroot, const std::string& version,
                            const std::optional<std::string>& split, const std::string& grid) {
  const GridSpec& g = GridByName(grid);
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dataroot, ec)) {
    RaiseAs(PyExc_FileNotFoundError, "dataroot '" + dataroot +
                                         "': no such directory (the directory holding " + version +
                                         "/, samples/, sweeps/)");
  }
  if (!fs::is_directory(fs::path(dataroot) / version, ec)) {
    RaiseAs(PyExc_FileNotFoundError, "dataroot '" + dataroot + "' has no " + version +
                                         "/ table directory (pass version='v1.0-mini' or the "
                                         "name of the directory that holds sample.json)");
  }
  nuscenes::LoadOptions lo(dataroot, version);
  if (split) {
    StatusOr<std::vector<std::string>> scenes = nuscenes::SplitScenes(*split, version);
    if (!scenes.ok()) throw py::value_error("split '" + *split + "': " + scenes.status().message());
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
  const std::unique_ptr<nuscenes::Dataset> owned = Unwrap(std::move(ds));
  const nuscenes::Dataset& d = *owned;
  if (split && d.scenes().empty()) {
    throw py::value_error("split '" + *split + "': none of its " +
                          std::to_string(lo.scene_names->size()) + " scenes is in " + dataroot +
                          "/" + version + " (split=None takes every scene)");
  }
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

  py::class_<GridSpec>(m, "Grid")
      .def_property_readonly("name", [](const GridSpec& g) { return std::string(g.name); })
      .def_property_readonly(
          "dims",
          [](const GridSpec& g) { return py::make_tuple(g.dims.x(), g.dims.y(), g.dims.z()); })
      .def_property_readonly("voxel_count", &GridSpec::VoxelCount)
      .def_property_readonly(
          "min", [](const GridSpec& g) { return py::make_tuple(g.min.x(), g.min.y(), g.min.z()); })
      .def_property_readonly("voxel_size",
                             [](const GridSpec& g) {
                               return py::make_tuple(g.voxel_size.x(), g.voxel_size.y(),
                                                     g.voxel_size.z());
                             })
      .def("__repr__", [](const GridSpec& g) { return "<visa grid " + std::string(g.name) + ">"; });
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
        "The training frames of a nuScenes split (see visa.frames_from_nuscenes).");
  m.def("grid", &GridByName, py::return_value_policy::reference, py::arg("name"),
        "The grid spec by name: 'occ3d' (OccWorld) or 'surroundocc' (GaussianWorld).");

  py::class_<VisaOptions>(m, "Options")
      .def(py::init<>())
      .def_static(
          "from_json",
          [](const std::string& text) {
            nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
            if (j.is_discarded()) throw py::value_error("options: not valid JSON");
            return Unwrap(trainer::VisaOptionsFromJson(j));
          },
          py::arg("text"))
      .def("to_json", [](const VisaOptions& o) { return trainer::VisaOptionsToJson(o).dump(); })
      .def_readwrite("seed", &VisaOptions::seed)
      .def("copy", [](const VisaOptions& o) { return VisaOptions(o); });

  py::class_<FrameBox>(m, "Box")
      .def(py::init(&MakeBox), py::arg("instance_token") = "", py::arg("box_index") = -1,
           py::arg("cls"), py::arg("center"), py::arg("size"), py::arg("yaw") = 0.0,
           py::arg("rotation") = py::none())
      .def_readonly("instance_token", &FrameBox::instance_token)
      .def_readonly("box_index", &FrameBox::box_index)
      .def_property_readonly("cls",
                             [](const FrameBox& b) { return std::string(ObjectClassName(b.cls)); })
      .def_property_readonly("center",
                             [](const FrameBox& b) {
                               const Eigen::Vector3d& c = b.box.center;
                               return py::make_tuple(c.x(), c.y(), c.z());
                             })
      .def_property_readonly("size",
                             [](const FrameBox& b) {
                               const Eigen::Vector3d& v = b.box.size;
                               return py::make_tuple(v.x(), v.y(), v.z());
                             })
      .def_property_readonly("rotation",
                             [](const FrameBox& b) {
                               const Eigen::Quaterniond& q = b.box.rotation;
                               return py::make_tuple(q.w(), q.x(), q.y(), q.z());
                             })
      .def("__repr__", &BoxRepr);

  py::class_<Frame>(m, "Frame")
      .def(py::init([](std::string scene, std::string sample, int frame_index,
                       std::vector<FrameBox> boxes) {
             return Frame{std::move(scene), std::move(sample), frame_index, std::move(boxes)};
           }),
           py::arg("scene_token") = "", py::arg("sample_token") = "", py::arg("frame_index") = -1,
           py::arg("boxes") = std::vector<FrameBox>())
      .def_readonly("scene_token", &Frame::scene_token)
      .def_readonly("sample_token", &Frame::sample_token)
      .def_readonly("frame_index", &Frame::frame_index)
      .def_readonly("boxes", &Frame::boxes)
      .def("__repr__", &FrameRepr)
      .def("audit_keys", [](const Frame& f) {
        std::vector<std::string> keys;
        for (const FrameBox& b : f.boxes) keys.push_back(trainer::AuditKeyOf(f, b));
        return keys;
      });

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
          "from_bank", [](const std::string& d) { return Unwrap(PyAuditSource::FromBank(d)); },
          py::arg("dir"))
      .def_static(
          "from_server",
          [](const std::string& address, const std::string& token, const std::string& token_file,
             double timeout_s, const std::string& tls_ca, const std::string& tls_cert,
             const std::string& tls_key, const std::string& tls_server_name, bool check,
             const std::string& view) {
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
            StatusOr<std::unique_ptr<PyAuditSource>> s = [&] {
              py::gil_scoped_release release;
              return PyAuditSource::FromServer(o);
            }();
            return Unwrap(std::move(s));
          },
          py::arg("address"), py::arg("token") = "", py::arg("token_file") = "",
          py::arg("timeout_s") = 30.0, py::arg("tls_ca") = "", py::arg("tls_cert") = "",
          py::arg("tls_key") = "", py::arg("tls_server_name") = "", py::arg("check") = true,
          py::arg("view") = "full")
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
             trainer::FetcherStats st = s.stats();
             py::dict d;
             d["hits"] = st.hits;
             d["misses"] = st.misses;
             d["source_calls"] = st.source_calls;
             d["prefetched_keys"] = st.prefetched_keys;
             d["evictions"] = st.evictions;
             return d;
           })
      .def(
          "dataset_prior",
          [](PyAuditSource& s, const VisaOptions& o) {
            return trainer::BuildDatasetConfusionPrior(Unwrap(s.AllRecords()), o);
          },
          py::arg("options"))
      .def_property_readonly("origin", &PyAuditSource::origin);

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
