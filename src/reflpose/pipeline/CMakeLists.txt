find_package(Threads REQUIRED)
reflpose_module(pipeline
  SOURCES solver_study.cc
  DEPS reflpose_core reflpose_solver Threads::Threads)
