// PLACEHOLDER (to be replaced): lets the tree build while this file is written.
#include "detail/formats.h"
#include "osteon/core/error.h"
#include "osteon/core/range_grid.h"
#include "osteon/core/topology.h"
namespace osteon::detail {
GeometryData read_off(std::string_view, const std::string& path) { throw FileError(path, "", "not yet"); }
std::string write_off(const TriMesh&, const std::vector<std::string>&) { throw Error("not yet"); }
}
