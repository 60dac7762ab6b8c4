// In-memory rendering: sphere placement, colours, determinism, removed-column marks, no X.
#include "rubble/render/collapse_renderer.hpp"

#include <dirent.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "rubble/render/offscreen.hpp"

namespace rubble::render {
namespace {

// Every test of this executable renders without a display.
const bool kDisplayUnset = [] {
  unsetenv("DISPLAY");
  unsetenv("WAYLAND_DISPLAY");
  return true;
}();

int ColorDistance(const std::uint8_t* p, Rgb8 c) {
  return std::max({std::abs(p[0] - c.r), std::abs(p[1] - c.g), std::abs(p[2] - c.b)});
}

Rgb8 At(const Image& im, double x, double y) {
  const std::uint8_t* p = im.Pixel(static_cast<int>(x), static_cast<int>(y));
  return {p[0], p[1], p[2]};
}

int SocketCount() {
  int count = 0;
  if (DIR* d = opendir("/proc/self/fd")) {
    while (dirent* e = readdir(d)) {
      char link[256] = {0};
      const std::string path = std::string("/proc/self/fd/") + e->d_name;
      if (readlink(path.c_str(), link, sizeof link - 1) > 0 &&
          std::strncmp(link, "socket:", 7) == 0) {
        ++count;
      }
    }
    closedir(d);
  }
  return count;
}

CollapseStyle SmallStyle(ColorBy color) {
  CollapseStyle s;
  s.width = 320;
  s.height = 240;
  s.color = color;
  s.legend = false;
  return s;
}

TEST(CollapseRendererTest, OneSphereShowsItsColourAtItsProjectedCentre) {
  ASSERT_EQ(std::getenv("DISPLAY"), nullptr);
  const int sockets_before = SocketCount();
  CollapseModel model;
  model.initial_position = {Vec3(1.0, 2.0, 3.0)};
  model.radius = {0.5};
  model.node_kind = {0};  // column
  CollapseRenderer r(model, SmallStyle(ColorBy::kMember));
  CollapseFrame f;
  f.position = model.initial_position;
  Image im;
  r.Render(f, im);
  ASSERT_EQ(im.width, 320);
  ASSERT_EQ(im.height, 240);
  const auto c = r.Project(Vec3(1.0, 2.0, 3.0));
  ASSERT_GT(c[0], 0);
  ASSERT_LT(c[0], 320);
  ASSERT_GT(c[1], 0);
  ASSERT_LT(c[1], 240);
  // The light is at the viewer: the centre of the impostor has the colour unshaded.
  EXPECT_LE(ColorDistance(im.Pixel(int(c[0]), int(c[1])), MemberColor(0)), 3)
      << "at " << c[0] << "," << c[1];
  // The sphere covers a disc of its radius: a point 0.7 r off centre in the image plane is
  // still sphere-coloured (hue), 1.6 r off is not.
  const auto up = r.Project(Vec3(1.0, 2.0, 3.0 + 0.5));  // top of the sphere, about
  const double pixel_radius = std::abs(up[1] - c[1]);
  ASSERT_GT(pixel_radius, 3.0);
  const Rgb8 inside = At(im, c[0] + 0.6 * pixel_radius, c[1]);
  EXPECT_GT(inside.b, inside.r + 30) << "inside the disc should be the (blue) column colour";
  const Rgb8 outside = At(im, c[0] + 1.6 * pixel_radius, c[1]);
  EXPECT_LT(outside.b, outside.r + 30) << "outside the disc should not be sphere-coloured";
  // Background far from the sphere (top right corner: sky gradient towards BackgroundColor()).
  EXPECT_LE(ColorDistance(im.Pixel(318, 1), BackgroundColor()), 4);
  EXPECT_EQ(SocketCount(), sockets_before) << "rendering opened a socket (X connection?)";
}

TEST(CollapseRendererTest, FragmentsGetDistinctColoursAndTheStandingPartIsGrey) {
  constexpr int kFragments = 6;
  CollapseModel model;
  std::vector<int> fragment;
  // Component 0 (standing): two nodes on the left; then kFragments pairs in a row.
  for (int c = 0; c <= kFragments; ++c) {
    for (int k = 0; k < 2; ++k) {
      model.initial_position.emplace_back(2.0 * c + 0.6 * k, 0, 1.0);
      model.radius.push_back(0.25);
      fragment.push_back(c);
    }
    model.connectivity.push_back(2 * c);
    model.connectivity.push_back(2 * c + 1);
  }
  std::vector<std::uint8_t> standing(kFragments + 1, 0);
  standing[0] = 1;
  CollapseStyle style = SmallStyle(ColorBy::kFragment);
  style.width = 640;
  style.camera = CameraView::kFront;
  CollapseRenderer r(model, style);
  CollapseFrame f;
  f.position = model.initial_position;
  f.fragment = fragment;
  f.standing = standing;
  Image im;
  r.Render(f, im);
  std::set<std::tuple<int, int, int>> colours;
  for (int c = 0; c <= kFragments; ++c) {
    const auto p = r.Project(model.initial_position[2 * c]);
    const Rgb8 got = At(im, p[0], p[1]);
    if (c == 0) {
      EXPECT_LE(ColorDistance(im.Pixel(int(p[0]), int(p[1])), StandingColor()), 3);
    } else {
      EXPECT_GT(ColorDistance(im.Pixel(int(p[0]), int(p[1])), StandingColor()), 40) << c;
      EXPECT_LE(ColorDistance(im.Pixel(int(p[0]), int(p[1])), FragmentColor(r.FragmentSlots()[c])),
                3)
          << c;
      colours.insert({got.r, got.g, got.b});
    }
  }
  EXPECT_EQ(colours.size(), static_cast<std::size_t>(kFragments));
}

TEST(CollapseRendererTest, FragmentPaletteIsDistinctAndFarFromGrey) {
  std::vector<Rgb8> palette;
  for (int i = 0; i < 48; ++i) palette.push_back(FragmentColor(i));
  for (std::size_t i = 0; i < palette.size(); ++i) {
    const Rgb8 c = palette[i];
    const int spread = std::max({c.r, c.g, c.b}) - std::min({c.r, c.g, c.b});
    EXPECT_GT(spread, 60) << "slot " << i << " is too grey";
    for (std::size_t j = 0; j < i; ++j) EXPECT_NE(palette[i], palette[j]) << i << " " << j;
  }
}

TEST(CollapseRendererTest, FragmentKeepsItsColourWhenAnotherBreaksOff) {
  CollapseModel model;
  for (int i = 0; i < 6; ++i) {
    model.initial_position.emplace_back(i, 0, 1);
    model.radius.push_back(0.3);
  }
  CollapseRenderer r(model, SmallStyle(ColorBy::kFragment));
  Image im;
  CollapseFrame f;
  f.position = model.initial_position;
  std::vector<int> a = {0, 0, 1, 1, 1, 1};  // 0 standing, 1 falling
  std::vector<std::uint8_t> standing_a = {1, 0};
  f.fragment = a;
  f.standing = standing_a;
  r.Render(f, im);
  const int slot = r.FragmentSlots()[1];
  std::vector<int> b = {0, 0, 2, 2, 1, 1};  // nodes 4, 5 break off as a new fragment
  std::vector<std::uint8_t> standing_b = {1, 0, 0};
  f.fragment = b;
  f.standing = standing_b;
  r.Render(f, im);
  EXPECT_EQ(r.FragmentSlots()[2], slot) << "the part keeping node 2 keeps its colour";
  EXPECT_NE(r.FragmentSlots()[1], slot);
}

CollapseModel Grid(int n) {
  CollapseModel m;
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        m.initial_position.emplace_back(i, j, k);
        m.radius.push_back(0.2);
        m.node_kind.push_back(k == 0 ? 0 : 2);
        const int id = (k * n + j) * n + i;
        if (i + 1 < n) m.connectivity.insert(m.connectivity.end(), {id, id + 1});
        if (k + 1 < n) m.connectivity.insert(m.connectivity.end(), {id, id + n * n});
      }
    }
  }
  return m;
}

TEST(CollapseRendererTest, SameInputRendersBitIdenticalImages) {
  const CollapseModel model = Grid(5);
  std::vector<Vec3> velocity(model.radius.size());
  for (std::size_t i = 0; i < velocity.size(); ++i) velocity[i] = Vec3(0, 0, -0.1 * i);
  Image first, second, third;
  for (Image* out : {&first, &second}) {
    CollapseStyle s = SmallStyle(ColorBy::kVelocity);
    s.legend = true;
    s.value_max = 12;
    CollapseRenderer r(model, s);
    CollapseFrame f;
    f.time = 0.125;
    f.position = model.initial_position;
    f.velocity = velocity;
    r.Render(f, *out);
    if (out == &second) r.Render(f, third);  // the same renderer again
  }
  ASSERT_EQ(first.rgb.size(), second.rgb.size());
  EXPECT_TRUE(first.rgb == second.rgb) << "two renderers gave different images";
  EXPECT_TRUE(second.rgb == third.rgb) << "rendering twice gave different images";
}

int CountNear(const Image& im, Rgb8 c, int tol) {
  int n = 0;
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) n += ColorDistance(im.Pixel(x, y), c) <= tol ? 1 : 0;
  }
  return n;
}

TEST(CollapseRendererTest, RemovedElementsAreMarkedAndFailedElementsGone) {
  CollapseModel model = Grid(4);
  const std::size_t ne = model.connectivity.size() / 2;
  model.removed.assign(ne, 0);
  std::vector<double> failure_time(ne, kInf);
  for (std::size_t e = 0; e < ne; ++e) {
    const Vec3& a = model.initial_position[model.connectivity[2 * e]];
    const Vec3& b = model.initial_position[model.connectivity[2 * e + 1]];
    if (a.x() == 0 && b.x() == 0 && a.y() == 0 && a.z() != b.z()) {  // a "column"
      model.removed[e] = 1;
      failure_time[e] = 0;
    }
  }
  CollapseStyle style = SmallStyle(ColorBy::kMember);
  CollapseRenderer marked(model, style);
  CollapseFrame f;
  f.position = model.initial_position;
  f.failure_time = failure_time;
  Image im;
  marked.Render(f, im);
  EXPECT_GT(CountNear(im, RemovedColor(), 10), 20);
  CollapseModel plain = model;
  plain.removed.clear();
  CollapseRenderer unmarked(plain, style);
  unmarked.Render(f, im);
  EXPECT_EQ(CountNear(im, RemovedColor(), 10), 0);
}

TEST(CollapseRendererTest, RejectsInconsistentInput) {
  CollapseModel model = Grid(2);
  model.radius.pop_back();
  EXPECT_THROW(CollapseRenderer(model, SmallStyle(ColorBy::kFragment)), std::invalid_argument);
  CollapseModel ok = Grid(2);
  CollapseRenderer r(ok, SmallStyle(ColorBy::kDamage));
  CollapseFrame f;
  f.position = ok.initial_position;
  Image im;
  EXPECT_THROW(r.Render(f, im), std::invalid_argument);  // damage without element values
}

TEST(CollapseRendererTest, ParsesSchemeAndCameraNames) {
  for (const char* s : {"fragment", "damage", "velocity", "member", "plastic"}) {
    ASSERT_TRUE(ParseColorBy(s).has_value()) << s;
    EXPECT_STREQ(ToString(*ParseColorBy(s)), s);
  }
  for (const char* s : {"iso", "front", "side", "top", "orbit"}) {
    ASSERT_TRUE(ParseCameraView(s).has_value()) << s;
    EXPECT_STREQ(ToString(*ParseCameraView(s)), s);
  }
  EXPECT_FALSE(ParseColorBy("speed").has_value());
  EXPECT_FALSE(ParseCameraView("back").has_value());
}

TEST(OffscreenContextTest, LinkSetupIsValid) {
  EXPECT_NO_THROW(OffscreenContext::CheckLinkSetup());
}

}  // namespace
}  // namespace rubble::render
