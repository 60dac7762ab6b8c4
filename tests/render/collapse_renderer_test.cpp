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

#include "rubble/render/image.hpp"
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
  style.members = MemberStyle::kLine;  // every node a sphere whose centre shows its colour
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
  for (const char* s : {"fragment", "damage", "velocity", "member", "plastic", "cause"}) {
    ASSERT_TRUE(ParseColorBy(s).has_value()) << s;
    EXPECT_STREQ(ToString(*ParseColorBy(s)), s);
  }
  for (const char* s : {"iso", "front", "side", "top", "orbit", "follow"}) {
    ASSERT_TRUE(ParseCameraView(s).has_value()) << s;
    EXPECT_STREQ(ToString(*ParseCameraView(s)), s);
  }
  for (const char* s : {"solid", "line"}) {
    ASSERT_TRUE(ParseMemberStyle(s).has_value()) << s;
    EXPECT_STREQ(ToString(*ParseMemberStyle(s)), s);
  }
  EXPECT_FALSE(ParseMemberStyle("tube").has_value());
  EXPECT_FALSE(ParseColorBy("speed").has_value());
  EXPECT_FALSE(ParseCameraView("back").has_value());
}

// The background is a vertical gradient: a pixel is background when it equals the image's left
// edge in its row.
bool IsBackground(const Image& im, double x, double y) {
  const int row = static_cast<int>(y);
  return ColorDistance(im.Pixel(static_cast<int>(x), row), At(im, 1, row)) <= 2;
}

// Standing: a clamped pair of nodes; fragments: loose spheres of known masses (their centres
// show their colour unshaded) and one pair.
struct LegendScene {
  CollapseModel model;
  std::vector<int> fragment = {0, 0, 1, 2, 3, 4, 4};
  std::vector<std::uint8_t> standing = {1, 0, 0, 0, 0};
  std::vector<double> mass = {0, 50, 5000, 500, 20};  // [kg] per component
  LegendScene() {
    const double x[] = {0, 0, 2, 4, 6, 8, 8.6};
    const double z[] = {0.5, 2, 1, 1, 1, 1, 1};
    for (int i = 0; i < 7; ++i) {
      model.initial_position.emplace_back(x[i], 0, z[i]);
      model.radius.push_back(0.4);
    }
    model.connectivity = {0, 1, 5, 6};
  }
};

TEST(CollapseRendererTest, LegendNamesTheHeaviestFragmentsInTheirDrawnColours) {
  const LegendScene scene;
  CollapseStyle style = SmallStyle(ColorBy::kFragment);
  style.width = 960;
  style.height = 540;
  style.legend = true;
  style.legend_fragments = 3;
  style.camera = CameraView::kFront;
  CollapseRenderer r(scene.model, style);
  CollapseFrame f;
  f.position = scene.model.initial_position;
  f.fragment = scene.fragment;
  f.standing = scene.standing;
  f.component_mass = scene.mass;
  Image im;
  r.Render(f, im);
  EXPECT_EQ(r.FragmentCount(), 4);
  const std::vector<LegendEntry>& legend = r.Legend();
  ASSERT_EQ(legend.size(), 4u);  // standing + the 3 heaviest of 4
  EXPECT_EQ(legend[0].label, "standing structure");
  EXPECT_EQ(legend[0].color, StandingColor());
  const int heaviest[] = {2, 3, 1};  // 5 t, 500 kg, 50 kg; 20 kg left out
  const char* labels[] = {"fragment 1: 5 t", "fragment 2: 500 kg", "fragment 3: 50 kg"};
  const auto box = r.LegendBox();
  ASSERT_LT(box[0], box[2]);
  for (int k = 0; k < 3; ++k) {
    const LegendEntry& e = legend[k + 1];
    EXPECT_EQ(e.component, heaviest[k]);
    EXPECT_EQ(e.label, labels[k]);
    EXPECT_DOUBLE_EQ(e.mass, scene.mass[heaviest[k]]);
    EXPECT_EQ(e.color, FragmentColor(r.FragmentSlots()[heaviest[k]]));
    // Drawn in that colour: the centre of its sphere ...
    const int node = heaviest[k] + 1;  // components 1..3 are nodes 2..4
    const auto p = r.Project(scene.model.initial_position[node]);
    EXPECT_LE(ColorDistance(im.Pixel(int(p[0]), int(p[1])), e.color), 3) << e.label;
    // ... and its swatch in the legend.
    int swatch = 0;
    for (int y = std::max(0, box[1]); y < std::min(im.height, box[3]); ++y) {
      for (int x = std::max(0, box[0]); x < std::min(im.width, box[2]); ++x) {
        swatch += ColorDistance(im.Pixel(x, y), e.color) <= 1 ? 1 : 0;
      }
    }
    EXPECT_GT(swatch, 20) << e.label << ": no swatch of its colour in the legend";
  }
}

TEST(CollapseRendererTest, NodesLeftOutAreMagentaAndNamedInTheLegend) {
  LegendScene scene;
  scene.fragment[3] = -1;  // the 5 t sphere: a removed-column node
  CollapseStyle style = SmallStyle(ColorBy::kFragment);
  style.legend = true;
  style.camera = CameraView::kFront;
  CollapseRenderer r(scene.model, style);
  CollapseFrame f;
  f.position = scene.model.initial_position;
  f.fragment = scene.fragment;
  f.standing = scene.standing;
  f.component_mass = scene.mass;
  Image im;
  r.Render(f, im);
  EXPECT_EQ(r.FragmentCount(), 3);
  EXPECT_EQ(r.Legend().back().label, "removed column");
  const auto p = r.Project(scene.model.initial_position[3]);
  EXPECT_LE(ColorDistance(im.Pixel(int(p[0]), int(p[1])), RemovedColor()), 3);
}

TEST(CollapseRendererTest, CameraFramesTheViewBoundsOrFollowsTheFrame) {
  CollapseModel model;
  for (int i = 0; i < 2; ++i) {
    model.initial_position.emplace_back(i, 0, 1);
    model.radius.push_back(0.3);
  }
  const Vec3 far(40, 30, 1);
  auto inside = [](const CollapseRenderer& r, const Vec3& p, const CollapseStyle& s) {
    const auto q = r.Project(p);
    return q[0] >= 0 && q[0] < s.width && q[1] >= 0 && q[1] < s.height;
  };
  CollapseStyle style = SmallStyle(ColorBy::kFragment);
  {
    CollapseRenderer initial(model, style);
    EXPECT_FALSE(inside(initial, far, style)) << "the initial framing already shows it";
  }
  CollapseModel bounded = model;
  bounded.view_bounds = std::array<double, 6>{-1, 41, -1, 31, 0, 2};
  CollapseRenderer whole(bounded, style);
  EXPECT_TRUE(inside(whole, far, style));

  style.camera = CameraView::kFollow;
  CollapseRenderer follow(model, style);
  std::vector<Vec3> position = model.initial_position;
  CollapseFrame f;
  f.position = position;
  Image im;
  follow.Render(f, im);
  EXPECT_FALSE(inside(follow, far, style));
  const auto a0 = follow.Project(position[0]), a1 = follow.Project(position[1]);
  const double near_span = std::abs(a1[0] - a0[0]);
  position[1] = far;  // a sphere flies off: in view at once
  follow.Render(f, im);
  EXPECT_TRUE(inside(follow, far, style));
  position[1] = Vec3(1, 0, 1);  // and comes back: the view shrinks smoothly, not at once
  follow.Render(f, im);
  const auto b0 = follow.Project(position[0]), b1 = follow.Project(position[1]);
  EXPECT_LT(std::abs(b1[0] - b0[0]), 0.9 * near_span);
  for (int k = 0; k < 40; ++k) follow.Render(f, im);
  const auto c0 = follow.Project(position[0]), c1 = follow.Project(position[1]);
  EXPECT_NEAR(std::abs(c1[0] - c0[0]), near_span, 0.05 * near_span);
}

TEST(CollapseRendererTest, SolidMembersHaveTheirSectionAndFailedOnesAreDropped) {
  CollapseModel model;
  model.initial_position = {Vec3(0, 0, 2), Vec3(4, 0, 2)};
  model.radius = {0.1, 0.1};
  model.connectivity = {0, 1};
  model.element_kind = {1};
  model.node_kind = {1, 1};
  model.element_depth = {1.0f};
  model.element_width = {0.6f};
  for (const MemberStyle members : {MemberStyle::kSolid, MemberStyle::kLine}) {
    CollapseStyle style = SmallStyle(ColorBy::kMember);
    style.camera = CameraView::kFront;
    style.members = members;
    CollapseRenderer r(model, style);
    CollapseFrame f;
    f.time = 1;
    f.position = model.initial_position;
    Image im;
    r.Render(f, im);
    const auto off_axis = r.Project(Vec3(2, 0, 2.4));  // inside the 1 m deep section
    const auto outside = r.Project(Vec3(2, 0, 2.7));
    EXPECT_EQ(IsBackground(im, off_axis[0], off_axis[1]), members == MemberStyle::kLine)
        << ToString(members);
    EXPECT_TRUE(IsBackground(im, outside[0], outside[1])) << ToString(members);
    // Failed: the member is gone, its nodes are loose spheres.
    const std::vector<double> failed = {0.5};
    f.failure_time = failed;
    r.Render(f, im);
    const auto mid = r.Project(Vec3(2, 0, 2));
    EXPECT_TRUE(IsBackground(im, mid[0], mid[1])) << ToString(members);
    const auto end = r.Project(model.initial_position[0]);
    EXPECT_LE(ColorDistance(im.Pixel(int(end[0]), int(end[1])), MemberColor(1)), 3);
  }
}

TEST(CollapseRendererTest, IntactSlabCellsAreShadedPanels) {
  // A 3 x 3 node slab grid of 2 m cells at z = 1, seen from the top.
  CollapseModel model;
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      model.initial_position.emplace_back(2.0 * i, 2.0 * j, 1);
      model.radius.push_back(0.05);
      model.node_kind.push_back(2);
    }
  }
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      const int n = 3 * j + i;
      if (i < 2) model.connectivity.insert(model.connectivity.end(), {n, n + 1});
      if (j < 2) model.connectivity.insert(model.connectivity.end(), {n, n + 3});
    }
  }
  const std::size_t ne = model.connectivity.size() / 2;
  model.element_kind.assign(ne, 2);
  CollapseStyle style = SmallStyle(ColorBy::kMember);
  style.camera = CameraView::kTop;
  CollapseRenderer r(model, style);
  std::vector<double> failure(ne, kInf);
  CollapseFrame f;
  f.time = 1;
  f.position = model.initial_position;
  f.failure_time = failure;
  Image im;
  r.Render(f, im);
  const auto cell = r.Project(Vec3(1, 1, 1)), other = r.Project(Vec3(3, 3, 1));
  EXPECT_FALSE(IsBackground(im, cell[0], cell[1]));
  EXPECT_FALSE(IsBackground(im, other[0], other[1]));
  failure[0] = 0.5;  // element 0-1, an edge of the first cell only
  r.Render(f, im);
  EXPECT_TRUE(IsBackground(im, cell[0], cell[1])) << "a cell with a failed edge is no panel";
  EXPECT_FALSE(IsBackground(im, other[0], other[1]));
}

TEST(OffscreenContextTest, LinkSetupIsValid) {
  EXPECT_NO_THROW(OffscreenContext::CheckLinkSetup());
}

}  // namespace
}  // namespace rubble::render
