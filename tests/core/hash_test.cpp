#include "osteon/core/hash.h"

#include "osteon/core/error.h"
#include "test_paths.h"

#include <gtest/gtest.h>

namespace osteon {
namespace {

TEST(Sha256, KnownVectors) {
  // FIPS 180-2 appendix B test vectors.
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(Sha256, FileEqualsBytesAndMissingFileIsAnError) {
  test::TempDir dir;
  test::write_text(dir.file("a.txt"), "abc");
  EXPECT_EQ(sha256_file_hex(dir.file("a.txt")), sha256_hex("abc"));
  EXPECT_THROW(sha256_file_hex(dir.file("missing.txt")), FileError);
}

// The bundled bones must be the exact bytes documented in fixtures/README.md.
TEST(Fixtures, BonesAreTheDocumentedBytes) {
  const std::pair<const char*, const char*> bones[] = {
      {"bones/tibia_L_VHF.ply", "22f6df7ba19d2b0947d10242935988003702f5c8852cbd0f47e7acc323b4c8e6"},
      {"bones/fibula_L_VHF.ply", "11e7b21027ec02b843ce6f724ee3bb7c2ac29b8f5627b8821934d15fc8369faf"},
      {"bones/talus_L_VHF.ply", "614700ead6a9a77ff696a7928b3434a728e9850cb17cec0c0208a7f25d969a30"},
      {"bones/patella_L_VHF.ply", "8495e14d12de051c73f2a06275106045e5bf3e016128426570382a3ef6843358"},
  };
  for (const auto& [file, sha] : bones) EXPECT_EQ(sha256_file_hex(test::fixture_path(file)), sha) << file;
}

}  // namespace
}  // namespace osteon
