// Basic geometric types shared by prep, runtime and tools.
// Units everywhere: millimetres (mm), seconds (s), kilograms (kg); forces in millinewtons (mN).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products and rotations are used everywhere
#include <cstdint>

namespace vessel {

// Row-major so that one row is one point and the storage is the flat array that a
// package section holds (#V by 3 in libigl's words).
using MatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX3i = Eigen::Matrix<int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatrixX4i = Eigen::Matrix<int32_t, Eigen::Dynamic, 4, Eigen::RowMajor>;
using MatrixX2i = Eigen::Matrix<int32_t, Eigen::Dynamic, 2, Eigen::RowMajor>;
using MatrixX9d = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;
using VectorXd = Eigen::VectorXd;
using VectorXi = Eigen::Matrix<int32_t, Eigen::Dynamic, 1>;
using Vector3d = Eigen::Vector3d;

// A triangle surface: vertices (#V by 3, mm) and triangles (#F by 3, vertex indices,
// counter-clockwise seen from outside, so normals point out of the vessel).
struct SurfaceMesh {
  MatrixX3d vertices;
  MatrixX3i triangles;
};

// A tetrahedral mesh: nodes (#N by 3, mm) and tets (#T by 4, node indices, positive
// orientation: (v1-v0)·((v2-v0)×(v3-v0)) > 0).
struct TetMesh {
  MatrixX3d nodes;
  MatrixX4i tets;
};

}  // namespace vessel
