// The `rubble` process as a user starts it: what it sets up before main.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

namespace {

// stdout and stderr of `ENV rubble --version` with libgomp's settings displayed.
std::string StartWith(const std::string& env) {
  const std::string cmd = "env -u GOMP_SPINCOUNT -u OMP_WAIT_POLICY OMP_DISPLAY_ENV=VERBOSE " +
                          env + " '" + RUBBLE_BINARY + "' --version 2>&1";
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[512];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
  }
  return out;
}

int Count(const std::string& text, const std::string& what) {
  int n = 0;
  for (std::size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// OpenMP's threads spin briefly at a barrier (docs/PERFORMANCE.md, "Shared machines"), unless
// the user chose a spin or a policy: libgomp reads the setting once, when it starts, so the
// process that runs has it (rubble starts itself once more to set it: apps/rubble/main.cpp).
TEST(Cli, ShortOpenMPSpinUnlessTheUserSetOne) {
  const std::string plain = StartWith("");
  // The last display is the process that runs: at most one start more.
  EXPECT_LE(Count(plain, "OPENMP DISPLAY ENVIRONMENT BEGIN"), 2) << plain;
  EXPECT_NE(plain.rfind("GOMP_SPINCOUNT = '1000'"), std::string::npos) << plain;
  EXPECT_GT(plain.rfind("GOMP_SPINCOUNT = '1000'"), plain.rfind("OPENMP DISPLAY ENVIRONMENT BEGIN"))
      << plain;
  EXPECT_NE(plain.find("rubble "), std::string::npos) << plain;

  const std::string own = StartWith("GOMP_SPINCOUNT=5000");
  EXPECT_EQ(Count(own, "OPENMP DISPLAY ENVIRONMENT BEGIN"), 1) << own;
  EXPECT_NE(own.find("GOMP_SPINCOUNT = '5000'"), std::string::npos) << own;

  const std::string policy = StartWith("OMP_WAIT_POLICY=active");
  EXPECT_EQ(policy.find("GOMP_SPINCOUNT = '1000'"), std::string::npos) << policy;
  EXPECT_NE(policy.find("OMP_WAIT_POLICY = 'ACTIVE'"), std::string::npos) << policy;
}

}  // namespace
