// The generator's shared module as the loader finds it: a module that is missing or is not one
// is a clear error naming the file (duetd then runs without previews). Loading the real module
// is PreviewTest's (it needs the committed model); this binary never opens it.

#include <gtest/gtest.h>
#include <stdlib.h>

#include <string>

#include "duet/base/file.h"
#include "generator/loader.h"
#include "tests/support/temp_dir.h"

namespace duet::gen {
namespace {

TEST(GeneratorLoaderTest, AMissingOrForeignModuleIsAnErrorNamingIt) {
  testing::TempDir dir;
  const std::string missing = dir.path() + "/nothing.so";
  ASSERT_EQ(::setenv("DUET_GENERATOR_MODULE", missing.c_str(), 1), 0);
  auto g = LoadGeneratorFromModule("body.pt", "face.pt");
  ASSERT_FALSE(g.ok());
  EXPECT_EQ(g.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(std::string(g.status().message()).find(missing), std::string::npos) << g.status();

  const std::string text = dir.path() + "/text.so";
  ASSERT_TRUE(WriteFileAtomically(text, "not an ELF file\n").ok());
  ASSERT_EQ(::setenv("DUET_GENERATOR_MODULE", text.c_str(), 1), 0);
  g = LoadGeneratorFromModule("body.pt", "face.pt");
  ASSERT_FALSE(g.ok());
  EXPECT_NE(std::string(g.status().message()).find(text), std::string::npos) << g.status();
  ::unsetenv("DUET_GENERATOR_MODULE");
}

}  // namespace
}  // namespace duet::gen
