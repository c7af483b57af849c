// visa._core's value types: Grid, Options, Box and Frame (python/core_types.h).
#include "python/core_types.h"

#include <pybind11/stl.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "core/suggest.h"
#include "core/taxonomy.h"
#include "trainer/audit_match.h"
#include "trainer/frame.h"
#include "trainer/grid.h"
#include "trainer/visa_options_json.h"

namespace py = pybind11;

namespace visa::python {

void RaiseAs(PyObject* type, const std::string& message) {
  PyErr_SetString(type, message.c_str());
  throw py::error_already_set();
}

void Raise(const Status& s) {
  // visa.errors.from_status picks the class by the code's name (visa/errors.py).
  py::object error = py::module_::import("visa.errors")
                         .attr("from_status")(std::string(StatusCodeName(s.code())), s.message());
  PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(error.ptr())), error.ptr());
  throw py::error_already_set();
}

namespace {

using trainer::Frame;
using trainer::FrameBox;
using trainer::GridSpec;
using trainer::VisaOptions;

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

// Options(paper defaults) or Options(use_graph=False, lambda_tax=0.05): the fields that differ
// from the paper's, in the JSON form's order.
std::string OptionsRepr(const VisaOptions& o) {
  const nlohmann::json mine = trainer::VisaOptionsToJson(o);
  const nlohmann::json paper = trainer::VisaOptionsToJson(VisaOptions());
  std::string changed;
  for (auto it = mine.begin(); it != mine.end(); ++it) {
    if (paper.contains(it.key()) && paper[it.key()] == it.value()) continue;
    std::string value = it.value().dump();
    if (it.value().is_boolean()) value = it.value().get<bool>() ? "True" : "False";
    if (it.value().is_string()) value = PyQuote(it.value().get<std::string>());
    changed += (changed.empty() ? "" : ", ") + it.key() + "=" + value;
  }
  return "Options(" + (changed.empty() ? std::string("paper defaults") : changed) + ")";
}

// A box's state for pickling: every field exactly (the rotation as stored, not re-normalized).
py::tuple BoxState(const FrameBox& b) {
  const Eigen::Vector3d& c = b.box.center;
  const Eigen::Vector3d& s = b.box.size;
  const Eigen::Quaterniond& q = b.box.rotation;
  return py::make_tuple(b.instance_token, b.box_index, std::string(ObjectClassName(b.cls)),
                        py::make_tuple(c.x(), c.y(), c.z()), py::make_tuple(s.x(), s.y(), s.z()),
                        py::make_tuple(q.w(), q.x(), q.y(), q.z()));
}

FrameBox BoxFromState(const py::tuple& t) {
  if (t.size() != 6) throw py::value_error("Box: a pickled state of 6 fields");
  const auto c = t[3].cast<std::array<double, 3>>();
  const auto q = t[5].cast<std::array<double, 4>>();
  FrameBox b = MakeBox(t[0].cast<std::string>(), t[1].cast<int>(), t[2].cast<std::string>(), c,
                       t[4].cast<std::array<double, 3>>(), 0.0, q);
  b.box.rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
  return b;
}

}  // namespace

void BindTypes(py::module_& m) {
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
      .def("copy", [](const VisaOptions& o) { return VisaOptions(o); })
      .def("__repr__", &OptionsRepr)
      .def(
          "__getattr__",
          [](const VisaOptions& o, const std::string& name) -> py::object {
            const nlohmann::json j = trainer::VisaOptionsToJson(o);
            if (!j.contains(name)) {
              std::string names;
              for (auto it = j.begin(); it != j.end(); ++it) {
                names += (names.empty() ? "" : ", ") + it.key();
              }
              throw py::attribute_error("visa.Options has no field '" + name +
                                        "'; its fields: " + names);
            }
            return py::module_::import("json").attr("loads")(j[name].dump());
          },
          py::arg("name"), "A field's value, by the name visa.options(...) takes (read only).")
      .def(py::pickle([](const VisaOptions& o) { return trainer::VisaOptionsToJson(o).dump(); },
                      [](const std::string& text) {
                        return Unwrap(trainer::VisaOptionsFromJson(nlohmann::json::parse(text)));
                      }));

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
      .def("__repr__", &BoxRepr)
      .def(py::pickle(&BoxState, &BoxFromState));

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
      .def(py::pickle(
          [](const Frame& f) {
            return py::make_tuple(f.scene_token, f.sample_token, f.frame_index, f.boxes);
          },
          [](const py::tuple& t) {
            if (t.size() != 4) throw py::value_error("Frame: a pickled state of 4 fields");
            return Frame{t[0].cast<std::string>(), t[1].cast<std::string>(), t[2].cast<int>(),
                         t[3].cast<std::vector<FrameBox>>()};
          }))
      .def("audit_keys", [](const Frame& f) {
        std::vector<std::string> keys;
        for (const FrameBox& b : f.boxes) keys.push_back(trainer::AuditKeyOf(f, b));
        return keys;
      });
}

}  // namespace visa::python
