find_package(OpenMP REQUIRED)
reflpose_module(match
  SOURCES dense_match.cc
  DEPS reflpose_core OpenMP::OpenMP_CXX)

reflpose_test(match_test
  SOURCES dense_match_test.cc
  DEPS reflpose_match)
