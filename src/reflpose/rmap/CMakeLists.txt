reflpose_module(rmap
  SOURCES rm_grid.cc estimate.cc rm_features.cc
  DEPS reflpose_core)

reflpose_test(rmap_test
  SOURCES rm_grid_test.cc
  DEPS reflpose_rmap)

# Against the renderer's ground-truth maps (links render for the test only).
if(TARGET reflpose_render)
  reflpose_test(rmap_render_test SOURCES rm_render_test.cc DEPS reflpose_rmap reflpose_render)
endif()
