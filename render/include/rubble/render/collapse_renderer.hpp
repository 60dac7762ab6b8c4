// Renders collapse frames headless: intact members as solids of their section size (boxes, slab
// panels) or as lines, loose nodes as shaded sphere impostors at their radii, the ground plane, a
// time label, a legend of the colours drawn and the elements removed by the protocol marked at
// their original place. Engine-independent input (plain arrays), so that
// it can be fed from a run file (run_render.hpp), a benchmark or a test.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "rubble/engine/types.hpp"
#include "rubble/render/image.hpp"

namespace rubble::render {

enum class ColorBy { kFragment, kDamage, kVelocity, kMember, kPlastic, kCause };
// kFollow looks like kIso but frames each frame's bounding box (smoothed); the others frame
// CollapseModel::view_bounds (the whole run) or, without it, the initial configuration.
enum class CameraView { kIso, kFront, kSide, kTop, kOrbit, kFollow };
// kSolid: members as boxes of their section (CollapseModel::element_depth/width), intact slab
// cells as shaded panels, spheres only for nodes without an intact element. kLine: every node a
// sphere, every intact element a line.
enum class MemberStyle { kSolid, kLine };

// "fragment" | "damage" | "velocity" | "member" | "plastic" | "cause"
const char* ToString(ColorBy c);
const char* ToString(CameraView c);   // "iso" | "front" | "side" | "top" | "orbit" | "follow"
const char* ToString(MemberStyle m);  // "solid" | "line"
std::optional<ColorBy> ParseColorBy(std::string_view s);
std::optional<CameraView> ParseCameraView(std::string_view s);
std::optional<MemberStyle> ParseMemberStyle(std::string_view s);

struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb8&, const Rgb8&) = default;
};

// Colours of the schemes (docs/rendering.md). Fragment colours come from an endless sequence of
// saturated hues: slot 0, 1, 2, ... are distinct from each other and from the grey.
Rgb8 StandingColor();                // the standing structure (fragment scheme)
Rgb8 FragmentColor(int slot);        // slot >= 0
Rgb8 MemberColor(int member_kind);   // MemberKind as int: -1 none, 0 column, 1 beam, 2 slab
Rgb8 RemovedColor();                 // marks of the elements the protocol removed
Rgb8 CauseColor(int failure_cause);  // FailureCause as int: 0 none (grey), 1 tension,
                                     // 2 compression, 3 rotation, 4 removed
Rgb8 BackgroundColor();              // top of the gradient background

// What does not change from frame to frame.
struct CollapseModel {
  std::vector<Vec3> initial_position;      // [N]: frames the camera, places the removed marks
  std::vector<double> radius;              // [N] [m]
  std::vector<std::int32_t> connectivity;  // [2E] node indices
  std::vector<std::int8_t> node_kind;      // [N] MemberKind as int, or empty
  std::vector<std::int8_t> element_kind;   // [E] MemberKind as int, or empty
  std::vector<std::uint8_t> removed;       // [E] 1 = removed by the protocol, or empty
  // Section of each element [m], or empty: from the node radii (the spheres' diameter).
  // depth: along the vertical for horizontal elements, along x for vertical ones; width across.
  std::vector<float> element_depth, element_width;  // [E]
  std::vector<std::int8_t> element_cause;  // [E] FailureCause as int (ColorBy::kCause), or empty
  // Box to frame (xmin, xmax, ymin, ymax, zmin, zmax) [m], e.g. all frames' spheres; empty = the
  // initial configuration. The ground plane spans it too.
  std::optional<std::array<double, 6>> view_bounds;
};

// One frame. Spans must stay valid during Render(); only those the scheme needs are read.
struct CollapseFrame {
  double time = 0;                         // [s]
  std::span<const Vec3> position;          // [N]
  std::span<const double> failure_time;    // [E]: element e intact when failure_time[e] > time;
                                           //      empty = every element intact
  std::span<const Vec3> velocity;          // [N]            (ColorBy::kVelocity)
  std::span<const int> fragment;           // [N] component  (ColorBy::kFragment); < 0: a
                                           //     node left out (removed column), magenta
  std::span<const std::uint8_t> standing;  // [components] 1 = holds a support: drawn grey
  std::span<const double> component_mass;  // [components] [kg] for the legend, or empty
                                           //     (then ranked by node count)
  std::span<const float> element_value;    // [E] damage or plastic (kDamage, kPlastic)
  std::string caption;                     // second line of the time label ("" = none)
};

struct CollapseStyle {
  int width = 1280, height = 720;
  ColorBy color = ColorBy::kFragment;
  CameraView camera = CameraView::kIso;
  double value_min = 0, value_max = 1;  // colour range of kDamage, kVelocity, kPlastic
  MemberStyle members = MemberStyle::kSolid;
  float line_width = 2;            // intact elements with MemberStyle::kLine [px]
  int legend_fragments = 5;        // fragments named in the legend (the heaviest)
  bool antialias = false;          // FXAA (about +110 ms per 1280x720 frame on llvmpipe)
  bool ambient_occlusion = false;  // screen-space AO (vtkSSAOPass); see docs/rendering.md
  bool legend = true;
};

// One swatch of the legend of a discrete scheme: its text and the colour it is drawn in.
struct LegendEntry {
  std::string label;   // e.g. "standing structure", "fragment 1: 12.3 t", "column"
  Rgb8 color;          // the colour of the nodes and members it names
  int component = -1;  // kFragment: the component it names (-1: not a fragment)
  double mass = 0;     // kFragment fragments: [kg] (node count when no masses were given)
  friend bool operator==(const LegendEntry&, const LegendEntry&) = default;
};

class CollapseRenderer {
 public:
  // Throws std::invalid_argument on inconsistent sizes, std::runtime_error when no OpenGL
  // context can be made (OffscreenContext).
  CollapseRenderer(CollapseModel model, const CollapseStyle& style);
  ~CollapseRenderer();
  CollapseRenderer(const CollapseRenderer&) = delete;
  CollapseRenderer& operator=(const CollapseRenderer&) = delete;

  // Extra azimuth [deg] about the vertical axis through the model's centre (orbit movies).
  void SetOrbitAngle(double degrees);
  // Renders `frame` into `image` (buffer reused). Throws std::invalid_argument on wrong sizes.
  void Render(const CollapseFrame& frame, Image& image);
  // Image pixel (x to the right, y down, pixel centres at +0.5) where world point `p` appears
  // with the current camera.
  std::array<double, 2> Project(const Vec3& p) const;
  // Fragment colour slot per component of the last frame rendered with kFragment (-1 standing).
  const std::vector<int>& FragmentSlots() const;
  // The legend's swatches as drawn in the last frame (top to bottom); empty for the continuous
  // schemes and without a legend.
  const std::vector<LegendEntry>& Legend() const;
  // kFragment: the falling fragments of the last frame (components not standing that hold a
  // node not left out), the count the legend's title gives.
  int FragmentCount() const;
  // Image pixel rectangle of the legend (x0, y0, x1, y1; y down), empty box without a legend.
  std::array<int, 4> LegendBox() const;
  const CollapseStyle& Style() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rubble::render
