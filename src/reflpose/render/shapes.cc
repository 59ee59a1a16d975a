// Mesh utilities, assimp loading and procedural primitives (shape.h).
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Dense>
#include <cmath>
#include <string>
#include <fstream>
#include <cstdio>
#include <stdexcept>
#include <sys/stat.h>

#include "reflpose/core/rotation.h"
#include "reflpose/render/sampling.h"
#include "reflpose/render/shape.h"

namespace reflpose {

void TriangleMesh::ComputeVertexNormals() {
  normals.assign(positions.size(), Vec3f::Zero());
  for (const Vec3i& t : triangles) {
    const Vec3f& a = positions[t[0]];
    const Vec3f n = (positions[t[1]] - a).cross(positions[t[2]] - a);  // |n| = 2 area
    for (int k = 0; k < 3; ++k) normals[t[k]] += n;
  }
  for (Vec3f& n : normals) {
    const float len = n.norm();
    n = len > 0 ? Vec3f(n / len) : Vec3f(0, 0, 1);
  }
}

void TriangleMesh::NormalizeToUnitSphere() {
  if (positions.empty()) return;
  Vec3f lo = positions[0], hi = positions[0];
  for (const Vec3f& p : positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec3f c = 0.5f * (lo + hi);
  float r = 0.0f;
  for (Vec3f& p : positions) {
    p -= c;
    r = std::max(r, p.norm());
  }
  if (r > 0)
    for (Vec3f& p : positions) p /= r;
}

void TriangleMesh::ApplyLinear(const Mat3& A) {
  const Eigen::Matrix3f Af = A.cast<float>();
  const Eigen::Matrix3f Nf = A.inverse().transpose().cast<float>();
  for (Vec3f& p : positions) p = Af * p;
  for (Vec3f& n : normals) n = (Nf * n).normalized();
}

double TriangleMesh::MaxRadius() const {
  double r = 0;
  for (const Vec3f& p : positions) r = std::max(r, double(p.norm()));
  return r;
}

void TriangleMesh::Check(const std::string& what) const {
  if (positions.empty() || triangles.empty()) throw std::runtime_error("mesh '" + what + "' has no triangles");
  for (const Vec3f& p : positions)
    if (!p.allFinite()) throw std::runtime_error("mesh '" + what + "' has non-finite vertex positions");
  const int n = int(positions.size());
  for (const Vec3i& t : triangles)
    if ((t.array() < 0).any() || (t.array() >= n).any())
      throw std::runtime_error("mesh '" + what + "' has out-of-range triangle indices");
}

namespace {

// A PLY header's vertex count, checked against the file size before assimp reads it (a header
// that claims far more vertices than the file can hold made assimp run for minutes).
void CheckPlyHeader(const std::string& path, long long file_size) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) return;  // not a PLY: assimp says so
  bool ascii = false;
  for (int k = 0; k < 200 && std::getline(in, line); ++k) {
    if (line.rfind("format ascii", 0) == 0) ascii = true;
    if (line.rfind("end_header", 0) == 0) break;
    long long n = 0;
    if (std::sscanf(line.c_str(), "element vertex %lld", &n) == 1) {
      const long long min_bytes = ascii ? 6 : 12;  // three numbers per vertex at the least
      if (n < 0 || n > file_size / min_bytes)
        throw std::runtime_error("cannot read mesh '" + path + "': its header claims " + std::to_string(n) +
                                 " vertices, more than the file's " + std::to_string(file_size) + " bytes can hold");
    }
  }
}

}  // namespace

TriangleMesh LoadMesh(const std::string& path, MeshUpAxis up, bool use_file_normals) {
  struct stat st;
  if (stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) {
    throw std::runtime_error("cannot read mesh '" + path + "': file does not exist (check the path or --assets)");
  }
  CheckPlyHeader(path, static_cast<long long>(st.st_size));
  Assimp::Importer importer;
  const aiScene* scene = nullptr;
  try {
    scene = importer.ReadFile(
        path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices |
                  aiProcess_FindDegenerates | aiProcess_SortByPType | (use_file_normals ? 0u : unsigned(aiProcess_DropNormals)));
  } catch (const std::bad_alloc&) {  // e.g. a header that claims billions of vertices
    throw std::runtime_error("cannot read mesh '" + path + "': out of memory (corrupt header or far too large a mesh)");
  }
  if (!scene || !scene->mRootNode || scene->mNumMeshes == 0) {
    const std::string why = importer.GetErrorString();
    throw std::runtime_error("cannot read mesh '" + path + "': " +
                             (why.empty() ? std::string("no mesh found (not a readable OBJ / PLY / mesh file)") : why));
  }
  TriangleMesh mesh;
  bool all_normals = true;
  std::vector<Vec3f> file_normals;
  auto convert = [up](const aiVector3D& p) {
    return up == MeshUpAxis::kYUp ? Vec3f(p.x, -p.z, p.y) : Vec3f(p.x, p.y, p.z);
  };
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* am = scene->mMeshes[m];
    if (!(am->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const int base = int(mesh.positions.size());
    all_normals = all_normals && am->HasNormals();
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      mesh.positions.push_back(convert(am->mVertices[v]));
      file_normals.push_back(am->HasNormals() ? convert(am->mNormals[v]) : Vec3f::Zero());
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;
      mesh.triangles.emplace_back(base + int(face.mIndices[0]), base + int(face.mIndices[1]),
                                  base + int(face.mIndices[2]));
    }
  }
  mesh.Check(path);
  mesh.NormalizeToUnitSphere();  // translation + uniform scale: normals unchanged
  mesh.ComputeVertexNormals();
  if (use_file_normals && all_normals) {
    for (size_t i = 0; i < file_normals.size(); ++i) {
      const float len = file_normals[i].norm();
      if (len > 0 && std::isfinite(len)) mesh.normals[i] = file_normals[i] / len;
    }
  }
  return mesh;
}

PrimitiveType ParsePrimitiveType(const std::string& name) {
  if (name == "ellipsoid") return PrimitiveType::kEllipsoid;
  if (name == "rounded_box") return PrimitiveType::kRoundedBox;
  if (name == "cylinder") return PrimitiveType::kCylinder;
  if (name == "torus") return PrimitiveType::kTorus;
  throw std::runtime_error("unknown primitive '" + name + "' (use ellipsoid, rounded_box, cylinder or torus)");
}

std::string PrimitiveTypeName(PrimitiveType t) {
  switch (t) {
    case PrimitiveType::kEllipsoid: return "ellipsoid";
    case PrimitiveType::kRoundedBox: return "rounded_box";
    case PrimitiveType::kCylinder: return "cylinder";
    case PrimitiveType::kTorus: return "torus";
  }
  return "?";
}

namespace {

double SignedPow(double x, double e) { return std::copysign(std::pow(std::abs(x), e), x); }

// Closed (theta, phi) grid with two poles; point(theta, phi) gives the surface.
template <typename F>
TriangleMesh SphereTopology(int n_theta, int n_phi, F point) {
  TriangleMesh m;
  m.positions.push_back(point(0.0, 0.0).template cast<float>());
  for (int i = 1; i < n_theta; ++i)
    for (int j = 0; j < n_phi; ++j)
      m.positions.push_back(point(kPi * i / n_theta, 2.0 * kPi * j / n_phi).template cast<float>());
  m.positions.push_back(point(kPi, 0.0).template cast<float>());
  const int south = int(m.positions.size()) - 1;
  auto idx = [&](int i, int j) { return 1 + (i - 1) * n_phi + ((j % n_phi) + n_phi) % n_phi; };
  for (int j = 0; j < n_phi; ++j) {
    m.triangles.emplace_back(0, idx(1, j), idx(1, j + 1));
    m.triangles.emplace_back(south, idx(n_theta - 1, j + 1), idx(n_theta - 1, j));
  }
  for (int i = 1; i < n_theta - 1; ++i)
    for (int j = 0; j < n_phi; ++j) {
      m.triangles.emplace_back(idx(i, j), idx(i + 1, j), idx(i + 1, j + 1));
      m.triangles.emplace_back(idx(i, j), idx(i + 1, j + 1), idx(i, j + 1));
    }
  return m;
}

TriangleMesh Torus(int n_u, int n_v, double minor) {
  TriangleMesh m;
  for (int i = 0; i < n_u; ++i)
    for (int j = 0; j < n_v; ++j) {
      const double u = 2.0 * kPi * i / n_u, v = 2.0 * kPi * j / n_v;
      const double rr = 1.0 + minor * std::cos(v);
      m.positions.emplace_back(float(rr * std::cos(u)), float(rr * std::sin(u)), float(minor * std::sin(v)));
    }
  auto idx = [&](int i, int j) { return (i % n_u) * n_v + (j % n_v); };
  for (int i = 0; i < n_u; ++i)
    for (int j = 0; j < n_v; ++j) {
      m.triangles.emplace_back(idx(i, j), idx(i + 1, j), idx(i + 1, j + 1));
      m.triangles.emplace_back(idx(i, j), idx(i + 1, j + 1), idx(i, j + 1));
    }
  return m;
}

}  // namespace

TriangleMesh MakePrimitive(const PrimitiveOptions& o) {
  if (o.resolution < 8) throw std::runtime_error("primitive resolution must be >= 8");
  if (!(o.size.minCoeff() > 0)) throw std::runtime_error("primitive size (semi-axes) must be > 0");
  const int nt = std::max(4, o.resolution / 2), np = o.resolution;
  const Vec3 a = o.size;
  const double e = std::clamp(o.roundness, 0.05, 1.0);
  TriangleMesh mesh;
  switch (o.type) {
    case PrimitiveType::kEllipsoid:
      mesh = SphereTopology(nt, np, [&](double t, double p) {
        return Vec3(a.x() * std::sin(t) * std::cos(p), a.y() * std::sin(t) * std::sin(p), a.z() * std::cos(t));
      });
      break;
    case PrimitiveType::kRoundedBox:  // superellipsoid, both exponents e
    case PrimitiveType::kCylinder: {  // superellipsoid, round in (x, y), square in z
      const double e2 = o.type == PrimitiveType::kRoundedBox ? e : 1.0;
      mesh = SphereTopology(nt, np, [&](double t, double p) {
        const double st = SignedPow(std::sin(t), e);
        return Vec3(a.x() * st * SignedPow(std::cos(p), e2), a.y() * st * SignedPow(std::sin(p), e2),
                    a.z() * SignedPow(std::cos(t), e));
      });
      break;
    }
    case PrimitiveType::kTorus: {
      const double minor = std::clamp(o.minor_radius, 0.05, 0.95);
      mesh = Torus(np, std::max(8, np / 2), minor);
      Mat3 S = a.asDiagonal();
      mesh.ApplyLinear(S / a.maxCoeff());
      break;
    }
  }
  mesh.ComputeVertexNormals();
  if (o.bumps.count > 0 && o.bumps.amplitude != 0.0) {
    Rng rng(o.seed, 7);
    const double scale = mesh.MaxRadius();
    std::vector<Vec3f> centres;
    std::vector<double> amps;
    for (int b = 0; b < o.bumps.count; ++b) {
      centres.push_back(mesh.positions[rng.UniformInt(int(mesh.positions.size()))]);
      amps.push_back(scale * o.bumps.amplitude * rng.Uniform(-1.0, 1.0));
    }
    const double inv2s2 = 1.0 / (2.0 * std::pow(o.bumps.width * scale, 2));
    std::vector<Vec3f> moved = mesh.positions;
    for (size_t v = 0; v < moved.size(); ++v) {
      double h = 0.0;
      for (size_t b = 0; b < centres.size(); ++b)
        h += amps[b] * std::exp(-(mesh.positions[v] - centres[b]).squaredNorm() * inv2s2);
      moved[v] += float(h) * mesh.normals[v];
    }
    mesh.positions = std::move(moved);
  }
  mesh.NormalizeToUnitSphere();
  mesh.ComputeVertexNormals();
  return mesh;
}

PrimitiveOptions RandomPrimitive(uint64_t seed, int resolution) {
  Rng rng(seed, 3);
  PrimitiveOptions o;
  o.type = PrimitiveType(rng.UniformInt(4));
  o.size = Vec3(1.0, rng.Uniform(0.5, 1.0), rng.Uniform(0.4, 1.0));
  o.roundness = rng.Uniform(0.2, 0.6);
  o.minor_radius = rng.Uniform(0.25, 0.5);
  o.resolution = resolution;
  o.bumps.count = rng.UniformInt(12);
  o.bumps.amplitude = rng.Uniform(0.02, 0.1);
  o.bumps.width = rng.Uniform(0.15, 0.4);
  o.seed = MixSeed(seed, 11);
  return o;
}

TriangleMesh MakeCompound(const std::vector<CompoundPart>& parts) {
  if (parts.empty()) throw std::invalid_argument("a compound shape needs at least one part");
  TriangleMesh out;
  for (const CompoundPart& part : parts) {
    if (!(part.scale > 0.0)) throw std::invalid_argument("compound part scale must be > 0");
    TriangleMesh m = MakePrimitive(part.primitive);
    m.ApplyLinear(part.scale * part.rotation);
    const int base = static_cast<int>(out.positions.size());
    for (const Vec3f& p : m.positions) out.positions.push_back(p + part.offset.cast<float>());
    for (const Vec3f& n : m.normals) out.normals.push_back(n);
    for (const Vec3i& t : m.triangles) out.triangles.push_back(t + Vec3i::Constant(base));
  }
  out.NormalizeToUnitSphere();  // translation + uniform scale: normals unchanged
  return out;
}

std::vector<CompoundPart> RandomCompound(uint64_t seed, int resolution) {
  Rng rng(seed, 5);
  std::vector<CompoundPart> parts;
  const int n = 2 + rng.UniformInt(4);
  for (int k = 0; k < n; ++k) {
    CompoundPart p;
    p.primitive = RandomPrimitive(MixSeed(seed, 100 + k), resolution);
    p.rotation = rng.Rotation();
    if (k == 0) {
      p.scale = rng.Uniform(0.7, 1.0);
    } else {
      p.scale = rng.Uniform(0.25, 0.6);
      Vec3 d(rng.Normal(), rng.Normal(), rng.Normal());
      p.offset = d.normalized() * rng.Uniform(0.35, 0.85);
    }
    parts.push_back(p);
  }
  return parts;
}

void CutOpenings(TriangleMesh* mesh, const std::vector<Opening>& openings) {
  if (openings.empty() || mesh->triangles.empty()) return;
  std::vector<Vec3f> centres;
  std::vector<float> r2;
  for (const Opening& o : openings) {
    if (!(o.direction.norm() > 0) || !o.direction.allFinite()) throw std::invalid_argument("an opening needs a non-zero direction");
    if (!(o.radius > 0)) throw std::invalid_argument("an opening's radius must be > 0");
    const Vec3f d = o.direction.normalized().cast<float>();
    size_t best = 0;
    for (size_t v = 1; v < mesh->positions.size(); ++v)
      if (mesh->positions[v].dot(d) > mesh->positions[best].dot(d)) best = v;
    centres.push_back(mesh->positions[best]);
    r2.push_back(float(o.radius * o.radius));
  }
  std::vector<Vec3i> kept;
  kept.reserve(mesh->triangles.size());
  for (const Vec3i& t : mesh->triangles) {
    const Vec3f c = (mesh->positions[t.x()] + mesh->positions[t.y()] + mesh->positions[t.z()]) / 3.0f;
    bool cut = false;
    for (size_t k = 0; k < centres.size() && !cut; ++k) cut = (c - centres[k]).squaredNorm() < r2[k];
    if (!cut) kept.push_back(t);
  }
  if (kept.empty()) throw std::runtime_error("the openings remove every triangle of the shape");
  mesh->triangles = std::move(kept);
}

}  // namespace reflpose
