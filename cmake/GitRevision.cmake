# Run at build time (cmake -P): writes OUT with the current git revision, touching it only when
# the revision changed, so `visa version` always names the commit it was built from.
execute_process(
  COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${SRC}
  OUTPUT_VARIABLE rev
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT rev AND DEFINED ENV{VISA_GIT_REVISION})
  set(rev "$ENV{VISA_GIT_REVISION}")  # a build without .git (the image's) is told the revision
endif()
if(NOT rev)
  set(rev "unknown")
endif()
set(text "#define VISA_GIT_REVISION \"${rev}\"\n")
if(EXISTS ${OUT})
  file(READ ${OUT} old)
endif()
if(NOT "${old}" STREQUAL "${text}")
  file(WRITE ${OUT} "${text}")
endif()
