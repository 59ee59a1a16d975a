reflpose_module(shape
  SOURCES silhouette.cc depth_fit.cc shape_metrics.cc integrate.cc
  DEPS reflpose_core reflpose_rmap reflpose_nn ${TORCH_LIBRARIES} opencv_core opencv_imgproc)
target_include_directories(reflpose_shape SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

reflpose_test(shape_test
  SOURCES shape_test.cc
  DEPS reflpose_shape)
