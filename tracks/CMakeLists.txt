# visa::tracks: a detector's or a tracker's output in the nuScenes submission formats (read
# streaming and validated against the dataset, written canonically), and the CenterPoint-style
# tracker of `visa track`. On nuscenes only (no OpenCV, no gRPC), so extract and the trainer
# can both link it.
visa_library(NAME visa_tracks ALIAS tracks SOURCES
  line_counting_buf.cc
  submission.cc
  submission_reader.cc
  tracker.cc
  tracked_dataset.cc
  PUBLIC visa::nuscenes visa::core)

visa_test(NAME tracks_test SOURCES submission_test.cc tracker_test.cc tracked_dataset_test.cc
  LIBS visa::tracks visa::testing visa::sim)
