// Paints one synthetic camera image (synthetic_dataset.h): ground and sky by ray casting (low
// saturation), then every box as a shaded solid in its class colour, far to near.
// Errors: INTERNAL naming the file that could not be written. Thread safety: pure.
#ifndef VISA_SIM_SYNTHETIC_PAINT_H_
#define VISA_SIM_SYNTHETIC_PAINT_H_

#include <string>

#include "core/status.h"
#include "sim/nuscenes_tables.h"
#include "sim/synthetic_world.h"

namespace visa::sim {

Status PaintCamera(const SampleToRender& sample, const CameraSpec& camera, const std::string& path,
                   int jpeg_quality);

}  // namespace visa::sim

#endif  // VISA_SIM_SYNTHETIC_PAINT_H_
