find_package(OpenMP REQUIRED)
reflpose_module(solver
  SOURCES options.cc combined_transform.cc decomposition.cc scores.cc step1.cc step2.cc
          joint_refine.cc translation.cc no_rm.cc two_step.cc synthetic.cc point_transform.cc
          dense_step1.cc
  DEPS reflpose_core Ceres::ceres OpenMP::OpenMP_CXX)

reflpose_test(solver_test
  SOURCES combined_transform_test.cc decomposition_test.cc cost_functions_test.cc
          ransac_test.cc two_step_test.cc point_transform_test.cc dense_step1_test.cc
  DEPS reflpose_solver)
