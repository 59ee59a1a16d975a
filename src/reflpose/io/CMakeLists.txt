reflpose_module(io
  SOURCES corrs_io.cc pose_io.cc plot.cc image_io.cc match_viz.cc display.cc camera_viz.cc
  DEPS reflpose_core reflpose_solver nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs OpenEXR::OpenEXR)
target_include_directories(reflpose_io SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

reflpose_test(io_test
  SOURCES corrs_io_test.cc image_io_test.cc
  DEPS reflpose_io)
