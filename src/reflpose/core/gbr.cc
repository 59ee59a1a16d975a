#include "reflpose/core/gbr.h"

namespace reflpose {

Vec3 GbrDistort(const Vec3& n, const Gbr& g) {
  return (GbrInverseTranspose(g) * n).normalized();
}

Vec3 GbrUndistort(const Vec3& n_distorted, const Gbr& g) {
  return (GbrMatrix(g).transpose() * n_distorted).normalized();
}

}  // namespace reflpose
