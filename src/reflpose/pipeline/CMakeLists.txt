find_package(Threads REQUIRED)
find_package(OpenMP REQUIRED)
reflpose_module(pipeline
  SOURCES solver_study.cc training_data.cc matcher.cc view_warp.cc match_bench.cc distortion.cc rm_training.cc rm_align.cc sfs_data.cc single_view.cc shape_bench.cc estimate.cc estimate_output.cc baselines.cc pairs_bench.cc
  DEPS reflpose_core reflpose_solver reflpose_io reflpose_nn reflpose_rmap reflpose_match reflpose_shape Threads::Threads OpenMP::OpenMP_CXX opencv_calib3d opencv_features2d opencv_imgcodecs)

reflpose_test(pipeline_test
  SOURCES matcher_test.cc view_warp_test.cc rm_training_test.cc rm_align_test.cc single_view_test.cc estimate_test.cc
  DEPS reflpose_pipeline)
if(TARGET pipeline_test)
  # Tests that need a trained model read the committed one (models/ is part of the checkout).
  target_compile_definitions(pipeline_test PRIVATE REFLPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(TARGET reflpose_render)
    # matcher_test renders a pair for the bench's diagnosis (the module itself does not render).
    target_link_libraries(pipeline_test PRIVATE reflpose_render)
    target_compile_definitions(pipeline_test PRIVATE REFLPOSE_HAVE_RENDER=1)
  endif()
endif()
