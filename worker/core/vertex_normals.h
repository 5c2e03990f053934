// Shading normals for a mesh that has none (a voxel remesh's LOD, a baked LOD): angle-weighted
// vertex normals (each triangle's unit normal weighted by its corner angle, Thuermer and Wuethrich
// 1998) over smoothing groups. Two triangles that share an edge are in one group at that edge's
// end points when their normals are within `crease_angle_degrees`; a vertex whose triangles fall
// into several groups (a box corner, a sharp rim, two fans touching at one point) is split, one
// copy per group. Adjacency is found on positions, not indices, so a UV seam (vertices split on
// texture coordinates) is smooth across. Without such normals every glTF viewer shades the mesh
// flat (the spec's rule for a primitive without NORMAL), and a low-poly LOD shows every facet.
#pragma once

#include "core/scene.h"

namespace lodsmith {

struct VertexNormalOptions {
  // Largest angle between two neighbouring triangles that is shaded smooth (degrees, 0..180):
  // 0 gives flat shading (a vertex copy per triangle), 180 one normal per position.
  double crease_angle_degrees = 60;
};

// `primitive` with unit NORMALs, its vertices split where creases separate their triangles
// (every other attribute copied to the copies; tangents are dropped, as they belong to the
// normals they were made for). Triangles are kept in order, with the same corners' attributes.
// A vertex of degenerate triangles only gets the normal of the triangles around its position,
// else +z. Deterministic.
Primitive WithVertexNormals(const Primitive& primitive, const VertexNormalOptions& options = {});

}  // namespace lodsmith
