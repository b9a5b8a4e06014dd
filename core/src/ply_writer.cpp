// PLACEHOLDER (to be replaced): lets the tree build while this file is written.
#include "detail/formats.h"
#include "osteon/core/error.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/topology.h"
namespace osteon::detail {
std::string write_ply(const TriMesh&, Encoding, const std::vector<std::string>&) { throw Error("PLY not yet"); }
}
