find_package(OpenMP REQUIRED)
reflpose_module(match
  SOURCES dense_match.cc rm_sift.cc
  DEPS reflpose_core reflpose_rmap OpenMP::OpenMP_CXX opencv_core opencv_imgproc opencv_features2d)
target_include_directories(reflpose_match SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

reflpose_test(match_test
  SOURCES dense_match_test.cc
  DEPS reflpose_match)
