add_executable(reflpose main.cc solve_command.cc synth_command.cc bench_command.cc demo_command.cc compare_command.cc train_command.cc match_command.cc
  render_command.cc dataset_command.cc shape_command.cc estimate_command.cc estimate_args.cc)
target_compile_definitions(reflpose PRIVATE REFLPOSE_VERSION="${PROJECT_VERSION}" REFLPOSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(reflpose PRIVATE reflpose_io reflpose_solver reflpose_pipeline reflpose_render CLI11::CLI11 reflpose_warnings)
set_target_properties(reflpose PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

reflpose_test(cli_test SOURCES cli_test.cc DEPS reflpose_io reflpose_solver)
if(TARGET cli_test)
  add_dependencies(cli_test reflpose)
  target_compile_definitions(cli_test PRIVATE REFLPOSE_CLI="$<TARGET_FILE:reflpose>")
endif()
