# visa::imaging: OpenCV's image codecs opened on first use (dlopen), so that the commands that
# decode or encode no image do not load libopencv_imgcodecs and the ~130 libraries it links.
get_filename_component(_imgcodecs_real ${OpenCV_imgcodecs_LIBRARY} REALPATH)
execute_process(COMMAND objdump -p ${_imgcodecs_real} OUTPUT_VARIABLE _imgcodecs_dyn)
string(REGEX MATCH "SONAME +([^\n ]+)" _ ${_imgcodecs_dyn})
set(VISA_IMGCODECS_SONAME ${CMAKE_MATCH_1})
if(NOT VISA_IMGCODECS_SONAME)
  message(FATAL_ERROR "no SONAME in ${_imgcodecs_real} (objdump -p)")
endif()
visa_library(NAME visa_imaging ALIAS imaging SOURCES image_codec.cc
  PUBLIC visa::core OpenCV::core PRIVATE ${CMAKE_DL_LIBS})
target_compile_definitions(visa_imaging PRIVATE VISA_IMGCODECS_SONAME="${VISA_IMGCODECS_SONAME}")

visa_test(NAME imaging_test SOURCES image_codec_test.cc
  LIBS visa::imaging OpenCV::imgcodecs ${CMAKE_DL_LIBS})
