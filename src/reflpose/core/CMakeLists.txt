reflpose_module(core
  SOURCES rotation.cc gbr.cc
  DEPS Eigen3::Eigen)

reflpose_test(core_test
  SOURCES rotation_test.cc gbr_test.cc reflection_test.cc
  DEPS reflpose_core)
