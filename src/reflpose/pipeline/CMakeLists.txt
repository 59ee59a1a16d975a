find_package(Threads REQUIRED)
reflpose_module(pipeline
  SOURCES solver_study.cc training_data.cc
  DEPS reflpose_core reflpose_solver reflpose_io reflpose_nn Threads::Threads)
