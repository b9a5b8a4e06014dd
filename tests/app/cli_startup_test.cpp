// The osteon executable starts without PCL and Open3D: they are modules loaded on first use
// (docs/core.md "Modules loaded on first use"), and the modules are where the loader looks.
#include <gtest/gtest.h>

#include <string>

#include "run_command.h"

namespace osteon {
namespace {

using test::run_command;
using test::shell_quote;

TEST(CliStartup, ExecutableDoesNotLinkPclOrOpen3D) {
  // What the dynamic loader would map at start (ldd's mechanism; nothing of osteon runs).
  const auto r = run_command("LD_TRACE_LOADED_OBJECTS=1 " + shell_quote(OSTEON_CLI_PATH));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("libtbb"), std::string::npos) << r.out;  // the listing is real
  EXPECT_EQ(r.out.find("libpcl"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("libOpen3D"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("libvtk"), std::string::npos) << r.out;
}

TEST(CliStartup, ModulesSitBesideTheExecutable) {
  const std::string exe = OSTEON_CLI_PATH;
  const std::string dir = exe.substr(0, exe.rfind('/') + 1);
  for (const char* module : {"osteon_core_pcd.so", "osteon_recon_pcl.so", "osteon_recon_open3d.so"}) {
    const auto r = run_command("test -f " + shell_quote(dir + module));
    EXPECT_EQ(r.exit_code, 0) << dir << module << " is missing";
  }
}

}  // namespace
}  // namespace osteon
