# visa::fileio: reading the files users give us (regular files only, with a size cap), for the
# components that take paths: extraction, the audit pipeline, submission, the trainer's readers.
visa_library(NAME visa_fileio ALIAS fileio SOURCES regular_file.cc PUBLIC visa::core)

visa_test(NAME fileio_test SOURCES regular_file_test.cc LIBS visa::fileio visa::testing)
