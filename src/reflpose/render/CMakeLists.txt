# render: environments, BRDFs, shapes, Embree ray casting, RM shading, ground truth,
# scene specs and the dataset writer (docs/render.md).

reflpose_module(render
  SOURCES sampling.cc environment.cc environments.cc materials.cc neural_brdf.cc
          reflectance_map.cc shapes.cc raycaster.cc renderer.cc scene_spec.cc pair_io.cc dataset.cc compare.cc
  DEPS reflpose_core reflpose_io embree assimp::assimp TBB::tbb nlohmann_json::nlohmann_json)

reflpose_test(render_test
  SOURCES physics_test.cc ground_truth_test.cc dataset_test.cc interreflection_test.cc
  DEPS reflpose_render)

# CLI-level checks of `reflpose render` (bad specs -> one-line error, non-zero exit).
reflpose_test(render_cli_test
  SOURCES render_cli_test.cc
  DEPS nlohmann_json::nlohmann_json)
if(TARGET render_cli_test)
  add_dependencies(render_cli_test reflpose)
  target_compile_definitions(render_cli_test PRIVATE REFLPOSE_CLI="$<TARGET_FILE:reflpose>")
endif()
