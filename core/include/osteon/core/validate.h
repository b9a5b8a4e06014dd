// osteon: entry-point validation of the core types.
#pragma once

#include "osteon/core/mesh.h"

#include <string>

namespace osteon {

/// Throws InvalidInput unless: every coordinate and normal is finite, every attribute has one
/// row per vertex (per face for face_scalars), and every index is in [0, #V).
/// `what` names the input in the message, e.g. "metrics::distance: mesh 'tibia.ply'".
void validate(const TriMesh& mesh, const std::string& what);

/// Throws InvalidInput unless every coordinate is finite and every attribute has one row per point.
void validate(const PointCloud& cloud, const std::string& what);

}  // namespace osteon
