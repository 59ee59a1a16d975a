// Shared Ceres settings of the solver's small dense problems (<= 10 parameters).
#pragma once

#include <ceres/ceres.h>

#include <cmath>

namespace reflpose {

// Solves a small dense problem single-threaded and silently; returns true when the
// solution is usable and every parameter is finite.
inline bool SolveSmallProblem(ceres::Problem* problem, const double* x, int num_params,
                              int max_iterations, double tolerance) {
  ceres::Solver::Options sopt;
  sopt.linear_solver_type = ceres::DENSE_QR;
  sopt.max_num_iterations = max_iterations;
  sopt.num_threads = 1;
  sopt.function_tolerance = tolerance;
  sopt.gradient_tolerance = tolerance * 1e-2;
  sopt.parameter_tolerance = tolerance;
  sopt.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(sopt, problem, &summary);
  if (!summary.IsSolutionUsable()) return false;
  for (int i = 0; i < num_params; ++i) {
    if (!std::isfinite(x[i])) return false;
  }
  return true;
}

}  // namespace reflpose
