reflpose_module(core
  SOURCES rotation.cc gbr.cc rm_layout.cc
  DEPS Eigen3::Eigen)

reflpose_test(core_test
  SOURCES rotation_test.cc gbr_test.cc reflection_test.cc rm_layout_test.cc
  DEPS reflpose_core)
