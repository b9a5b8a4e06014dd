// PLACEHOLDER (to be replaced): lets the tree build while this file is written.
#include "detail/formats.h"
#include "osteon/core/error.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/topology.h"
namespace osteon {
TriMesh triangulate_range_grid(const Points3&, const RangeGrid&, const RangeGridMeshOptions&) { throw Error("not yet"); }
}
