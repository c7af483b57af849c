// The world of the synthetic dataset (synthetic_dataset.h): a road layout and the objects on
// it, shared by the table writer, the image painter and the occupancy labeller.
// Thread safety: immutable after construction; safe to read from many threads.
#ifndef VISA_SIM_SYNTHETIC_WORLD_H_
#define VISA_SIM_SYNTHETIC_WORLD_H_

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "core/taxonomy.h"
#include "nuscenes/geometry.h"

namespace visa::sim {

// Road centre line y = RoadCenter(x) in the global frame; the road is 14 m wide, then 3 m of
// sidewalk, 10 m of terrain (with trees), then buildings.
double RoadCenter(double x);
double RoadHeading(double x);
// Occupancy value of the ground/stuff column at global (x, y) for a voxel centred at height z
// with vertical size dz: 11 driveable, 13 sidewalk, 14 terrain, 15 manmade, 16 vegetation, or
// 17 (free).
int StuffLabel(double x, double y, double z, double dz);

// One object box in one sample.
struct PlacedBox {
  nuscenes::Box3D box;  // global
  std::optional<ObjectClass> cls;
  int kind = 0;  // index into the generator's kinds (category)
  int object = 0;
};

// What the painter and the labeller need of one sample.
struct SampleToRender {
  std::string sample_token, scene_name;
  nuscenes::Pose ego;                  // ego -> global (all sensors share it)
  std::vector<std::string> filenames;  // per channel, six cameras then LIDAR_TOP
  std::vector<PlacedBox> boxes;        // every annotated box of the sample
};

}  // namespace visa::sim

#endif  // VISA_SIM_SYNTHETIC_WORLD_H_
