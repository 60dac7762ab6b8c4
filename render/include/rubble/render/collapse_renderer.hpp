// Renders collapse frames headless: nodes as shaded sphere impostors at their radii, intact
// elements as lines, the ground plane, a time label, a colour legend and the elements removed by
// the protocol marked at their original place. Engine-independent input (plain arrays), so that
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

enum class ColorBy { kFragment, kDamage, kVelocity, kMember, kPlastic };
enum class CameraView { kIso, kFront, kSide, kTop, kOrbit };

const char* ToString(ColorBy c);     // "fragment" | "damage" | "velocity" | "member" | "plastic"
const char* ToString(CameraView c);  // "iso" | "front" | "side" | "top" | "orbit"
std::optional<ColorBy> ParseColorBy(std::string_view s);
std::optional<CameraView> ParseCameraView(std::string_view s);

struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
  friend bool operator==(const Rgb8&, const Rgb8&) = default;
};

// Colours of the schemes (docs/rendering.md). Fragment colours come from an endless sequence of
// saturated hues: slot 0, 1, 2, ... are distinct from each other and from the grey.
Rgb8 StandingColor();               // the standing structure (fragment scheme)
Rgb8 FragmentColor(int slot);       // slot >= 0
Rgb8 MemberColor(int member_kind);  // MemberKind as int: -1 none, 0 column, 1 beam, 2 slab
Rgb8 RemovedColor();                // marks of the elements the protocol removed
Rgb8 BackgroundColor();             // top of the gradient background

// What does not change from frame to frame.
struct CollapseModel {
  std::vector<Vec3> initial_position;      // [N]: frames the camera, places the removed marks
  std::vector<double> radius;              // [N] [m]
  std::vector<std::int32_t> connectivity;  // [2E] node indices
  std::vector<std::int8_t> node_kind;      // [N] MemberKind as int, or empty
  std::vector<std::int8_t> element_kind;   // [E] MemberKind as int, or empty
  std::vector<std::uint8_t> removed;       // [E] 1 = removed by the protocol, or empty
};

// One frame. Spans must stay valid during Render(); only those the scheme needs are read.
struct CollapseFrame {
  double time = 0;                         // [s]
  std::span<const Vec3> position;          // [N]
  std::span<const double> failure_time;    // [E]: element e intact when failure_time[e] > time;
                                           //      empty = every element intact
  std::span<const Vec3> velocity;          // [N]            (ColorBy::kVelocity)
  std::span<const int> fragment;           // [N] component  (ColorBy::kFragment)
  std::span<const std::uint8_t> standing;  // [components] 1 = holds a support: drawn grey
  std::span<const float> element_value;    // [E] damage or plastic (kDamage, kPlastic)
  std::string caption;                     // second line of the time label ("" = none)
};

struct CollapseStyle {
  int width = 1280, height = 720;
  ColorBy color = ColorBy::kFragment;
  CameraView camera = CameraView::kIso;
  double value_min = 0, value_max = 1;  // colour range of kDamage, kVelocity, kPlastic
  float line_width = 2;                 // intact elements [px]
  bool antialias = false;               // FXAA (about +110 ms per 1280x720 frame on llvmpipe)
  bool legend = true;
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
  const CollapseStyle& Style() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rubble::render
