// The README's figures about the demo (`scripts/demo.sh`: examples/demo-collapse.toml run to
// rest, analysed) are the ones the demo produces: the README is read, its numbers parsed, and
// the demo's run and analysis compared with them. A change that moves the demo fails here
// until the README says what the demo now does.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>

#include "common/test_files.hpp"

namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;
using rubble::test::ReadText;

// The first match of `pattern` in `text`, group 1; fails the test when there is none.
std::string Find(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (!std::regex_search(text, m, std::regex(pattern))) {
    ADD_FAILURE() << "README.md has no match for /" << pattern << "/";
    return "";
  }
  return m[1].str();
}

long Integer(std::string s) {
  std::erase(s, ',');
  return s.empty() ? -1 : std::stol(s);
}

TEST(Readme, DemoFiguresAreTheDemos) {
  const std::string readme = ReadText(fs::path(RUBBLE_SOURCE_DIR) / "README.md");
  // "... a partial collapse, DR = 0.5 (the four panels ...), 335 failed elements, 82 fragments"
  const std::string collapse = Find(readme, R"(: an? (\w+) collapse, DR = )");
  const double dr = std::stod("0" + Find(readme, R"(collapse, DR = ([0-9.]+))"));
  const long failed = Integer(Find(readme, R"(([0-9,]+) failed elements, [0-9,]+ fragments)"));
  const long fragments = Integer(Find(readme, R"([0-9,]+ failed elements, ([0-9,]+) fragments)"));
  // "... the collapse runs to rest (t = 1.30 s)" and "collapse.mp4`, 131 frames"
  const double rest = std::stod("0" + Find(readme, R"(runs to rest \(t = ([0-9.]+) s\))"));
  const long frames = Integer(Find(readme, R"(collapse\.mp4`, ([0-9,]+) frames)"));

  const fs::path dir = fs::temp_directory_path() / ("rubble_readme_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string run = (dir / "demo.h5").string();
  const std::string cmd = std::string("cd '") + RUBBLE_SOURCE_DIR + "' && '" + RUBBLE_BINARY +
                          "' run examples/demo-collapse.toml -q -o '" + run + "' --summary-json '" +
                          (dir / "run.json").string() + "' 2>'" + (dir / "run.log").string() +
                          "' && '" + RUBBLE_BINARY + "' analyze '" + run + "' --json '" +
                          (dir / "report.json").string() + "' >/dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << ReadText(dir / "run.log");
  const Json summary = Json::parse(ReadText(dir / "run.json"));
  const Json report = Json::parse(ReadText(dir / "report.json"));

  EXPECT_EQ(summary["end_phase"], "rest");
  EXPECT_EQ(report["classification"]["collapse"], collapse);
  EXPECT_NEAR(report["demolition"]["dr"].get<double>(), dr, 1e-9);
  EXPECT_EQ(summary["failed_elements"].get<long>(), failed);
  EXPECT_EQ(report["fragments"]["count"].get<long>(), fragments);
  // The README gives the time of rest to 0.01 s; the movie has a frame per stored frame.
  EXPECT_NEAR(report["frame"]["time"].get<double>(), rest, 0.005 + 1e-9);
  EXPECT_EQ(report["run"]["frames"].get<long>(), frames);
  fs::remove_all(dir);
}

}  // namespace
