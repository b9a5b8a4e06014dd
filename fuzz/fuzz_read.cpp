// libFuzzer harness for one reader (OSTEON_FUZZ_FORMAT). Any exception other than
// osteon::Error, any crash, leak, hang or sanitizer report is a finding.
#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/validate.h"

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <unistd.h>

namespace {

const osteon::FileFormat kFormat = *osteon::parse_file_format(OSTEON_FUZZ_FORMAT);

void read_one(const std::uint8_t* data, std::size_t size) {
  osteon::ReadOptions options;
  options.format = kFormat;
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  osteon::GeometryData geometry;
  if (kFormat == osteon::FileFormat::Pcd) {
    // PCL reads from disk only.
    static const std::string path = "/tmp/osteon_fuzz_" + std::to_string(::getpid()) + ".pcd";
    if (FILE* f = std::fopen(path.c_str(), "wb")) {
      std::fwrite(data, 1, size, f);
      std::fclose(f);
    }
    geometry = osteon::read_geometry(path, options);
  } else {
    geometry = osteon::read_geometry_from_memory(bytes, "fuzz." OSTEON_FUZZ_FORMAT, options);
  }
  // What a reader returns must be a valid mesh: indices in range, attribute shapes right.
  osteon::validate(geometry.mesh, "fuzz");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    read_one(data, size);
  } catch (const osteon::FileError&) {
  } catch (const osteon::InvalidInput&) {
    // A reader returned a mesh that validate() rejects: that is a reader bug.
    __builtin_trap();
  }
  return 0;
}
