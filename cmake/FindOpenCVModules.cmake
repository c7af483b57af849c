# Finds the OpenCV modules core, imgproc and imgcodecs from Debian's per-module -dev packages.
# Those packages ship headers and libraries but not OpenCVConfig.cmake (only the whole
# libopencv-dev, which pulls in GTK and Qt, does), so the imported targets are made here:
#   OpenCV::core, OpenCV::imgproc, OpenCV::imgcodecs, and OpenCV_VERSION.
find_path(OpenCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
foreach(module core imgproc imgcodecs)
  find_library(OpenCV_${module}_LIBRARY NAMES opencv_${module} REQUIRED)
  add_library(OpenCV::${module} UNKNOWN IMPORTED)
  set_target_properties(OpenCV::${module} PROPERTIES
    IMPORTED_LOCATION ${OpenCV_${module}_LIBRARY}
    INTERFACE_INCLUDE_DIRECTORIES ${OpenCV_INCLUDE_DIR})
endforeach()
set_property(TARGET OpenCV::imgproc PROPERTY INTERFACE_LINK_LIBRARIES OpenCV::core)
set_property(TARGET OpenCV::imgcodecs PROPERTY INTERFACE_LINK_LIBRARIES OpenCV::imgproc)
file(STRINGS ${OpenCV_INCLUDE_DIR}/opencv2/core/version.hpp _v REGEX "#define CV_VERSION_(MAJOR|MINOR|REVISION) ")
string(REGEX REPLACE ".*MAJOR +([0-9]+).*MINOR +([0-9]+).*REVISION +([0-9]+).*" "\\1.\\2.\\3" OpenCV_VERSION "${_v}")
message(STATUS "OpenCV ${OpenCV_VERSION}: ${OpenCV_INCLUDE_DIR}")
set(OpenCV_LIBS OpenCV::core OpenCV::imgproc OpenCV::imgcodecs)
