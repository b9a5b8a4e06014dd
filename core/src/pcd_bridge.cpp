// PLACEHOLDER (to be replaced): lets the tree build while this file is written.
#include "detail/formats.h"
#include "osteon/core/error.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/topology.h"
namespace osteon::detail {
GeometryData read_pcd_file(const std::string& path) { throw FileError(path, "", "not yet"); }
void write_pcd_file(const std::string&, const TriMesh&, Encoding) { throw Error("not yet"); }
}
