# visa::audit: the audit engine `visa audit` and `visa serve` share, without gRPC: the pipeline
# (bank lock, bank, VLM client, run, worker, drain), the worker loop over visa::vlm, the manifest
# enqueuer, the intake's limits and image check, crop resizing, the task pool and the log.
# libjpeg-turbo and libpng directly: the image check needs their warnings and a scan limit,
# which OpenCV's imdecode hides.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
visa_library(NAME visa_audit ALIAS audit SOURCES
  audit_pipeline.cc
  audit_worker.cc
  audit_worker_writes.cc
  bank_lock.cc
  crop_resize.cc
  image_check.cc
  limits.cc
  log.cc
  manifest_enqueuer.cc
  task_pool.cc
  PUBLIC visa::core visa::fileio visa::storage visa::vlm
  PRIVATE visa::imaging OpenCV::imgproc JPEG::JPEG PNG::PNG)

visa_test(NAME audit_pipeline_test SOURCES audit_pipeline_test.cc manifest_enqueuer_test.cc
  LIBS visa::audit visa::testing visa::sim visa::storage_testing LABELS unit server)
visa_test(NAME audit_unit_test
  SOURCES limits_test.cc log_test.cc image_check_test.cc task_pool_test.cc crop_resize_test.cc
  LIBS visa::audit visa::testing visa::sim OpenCV::imgcodecs LABELS unit server)
