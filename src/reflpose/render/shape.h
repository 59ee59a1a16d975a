// Triangle meshes, mesh loading (assimp), procedural primitives with height-field bumps
// (shapes.cc), and Embree 3 ray casting (raycaster.cc).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "reflpose/core/types.h"

namespace reflpose {

using Vec3f = Eigen::Vector3f;
using Vec3i = Eigen::Vector3i;

// Indexed triangle mesh in world units, with per-vertex shading normals (smooth shading).
struct TriangleMesh {
  std::vector<Vec3f> positions;
  std::vector<Vec3f> normals;     // unit, one per position (empty until computed)
  std::vector<Vec3i> triangles;   // counter-clockwise = outward

  // Area-weighted vertex normals from the faces (Blender's smooth shading analogue).
  void ComputeVertexNormals();
  // Centres the bounding box at the origin and scales the farthest vertex to radius 1.
  void NormalizeToUnitSphere();
  // p -> A p; normals -> Norm(A^-T n). A must be invertible.
  void ApplyLinear(const Mat3& A);
  double MaxRadius() const;
  // Throws if empty, indices out of range, or non-finite positions.
  void Check(const std::string& what) const;
};

// Axis convention of a mesh file. kYUp converts file (x, y, z) to world (x, -z, y), as
// Blender's OBJ/PLY importer does; kZUp keeps coordinates.
enum class MeshUpAxis { kYUp, kZUp };

// Loads OBJ/PLY/... via assimp (triangulated, identical vertices joined), converts axes,
// normalises into the unit sphere. Shading normals: the file's own (kept split at
// creases, as Blender's importer does) if it has them and use_file_normals, else smooth
// area-weighted vertex normals. Throws with the path on a missing or unparsable file.
TriangleMesh LoadMesh(const std::string& path, MeshUpAxis up = MeshUpAxis::kYUp, bool use_file_normals = true);

enum class PrimitiveType { kEllipsoid, kRoundedBox, kCylinder, kTorus };
PrimitiveType ParsePrimitiveType(const std::string& name);  // "ellipsoid", "rounded_box", ...
std::string PrimitiveTypeName(PrimitiveType t);

// Smooth random height field added along the normal: sum of Gaussian bumps centred on
// random surface points (the paper's training shapes: primitives with bumps).
struct BumpOptions {
  int count = 0;            // number of bumps
  double amplitude = 0.06;  // max |height| [fraction of the unit radius]
  double width = 0.25;      // Gaussian sigma [world units, before normalisation]
};

struct PrimitiveOptions {
  PrimitiveType type = PrimitiveType::kEllipsoid;
  Vec3 size = Vec3(1.0, 0.8, 0.6);  // semi-axes (x, y, z) before normalisation [world units]
  double roundness = 0.25;          // superquadric exponent of box/cylinder edges, (0, 1]
  double minor_radius = 0.35;       // torus tube radius / major radius, (0, 1)
  int resolution = 96;              // parameter-grid steps around the longest loop
  BumpOptions bumps;
  uint64_t seed = 0;                // bump placement
};

// Triangulates the primitive, adds the bumps, normalises into the unit sphere, computes
// smooth normals.
TriangleMesh MakePrimitive(const PrimitiveOptions& options);

// Random primitive options (type, proportions, bumps) from a seed, for datasets.
PrimitiveOptions RandomPrimitive(uint64_t seed, int resolution = 96);

// One part of a compound shape: the primitive (in the unit sphere, MakePrimitive) scaled by
// scale, rotated by rotation and moved by offset.
struct CompoundPart {
  PrimitiveOptions primitive;
  double scale = 0.5;
  Mat3 rotation = Mat3::Identity();
  Vec3 offset = Vec3::Zero();
};
// The union of the parts (their meshes side by side; the ray caster sees the outer surface),
// normalised into the unit sphere. Overlapping parts give creases, concave regions and
// self-occlusion, which single primitives do not have. Throws on no parts or scale <= 0.
TriangleMesh MakeCompound(const std::vector<CompoundPart>& parts);
// Random compound from a seed: a body (scale 0.7-1, at the origin) and 1-4 attached parts
// (scale 0.25-0.6, centred 0.35-0.85 from the origin in a random direction), every part a random
// primitive in a random orientation.
std::vector<CompoundPart> RandomCompound(uint64_t seed, int resolution = 96);

// A window cut into a surface: every triangle whose centroid lies within `radius` of the
// mesh's support point in `direction` (the vertex farthest along it) is removed. Cutting
// closed shapes open gives shells whose inside is seen through the opening (a car body seen
// through its windows); the renderer shades back faces with the flipped normal.
struct Opening {
  Vec3 direction = Vec3::UnitZ();  // any non-zero vector (normalised)
  double radius = 0.5;             // [world units; meshes and primitives fill the unit sphere]
};
// Removes the openings' triangles (vertices are kept). Throws std::invalid_argument on a zero
// direction or radius <= 0, and std::runtime_error when no triangle would be left.
void CutOpenings(TriangleMesh* mesh, const std::vector<Opening>& openings);

}  // namespace reflpose
