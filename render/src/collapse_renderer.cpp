// CollapseRenderer: the VTK scene of a collapse frame (see collapse_renderer.hpp).
#include "rubble/render/collapse_renderer.hpp"

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkColorTransferFunction.h>
#include <vtkCoordinate.h>
#include <vtkFloatArray.h>
#include <vtkGenericOpenGLRenderWindow.h>
#include <vtkIdTypeArray.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPlaneSource.h>
#include <vtkPointData.h>
#include <vtkPointGaussianMapper.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVariant.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <unordered_map>

#include "rubble/engine/outcomes.hpp"
#include "rubble/render/offscreen.hpp"
#include "text_style.hpp"

namespace rubble::render {

namespace {

// Sphere impostor: discard outside the unit disc, shade with a light at the viewer so that the
// centre of a sphere shows its colour unchanged and the rim darkens.
constexpr const char* kSphereSplatShader =
    "//VTK::Color::Impl\n"
    "float rr = dot(offsetVCVSOutput.xy, offsetVCVSOutput.xy);\n"
    "if (rr > 1.0) { discard; }\n"
    "float shade = 0.3 + 0.7 * sqrt(1.0 - rr);\n"
    "ambientColor *= shade;\n"
    "diffuseColor *= shade;\n";

constexpr double kDegree = kPi / 180.0;
constexpr double kViewAngle = 30.0;  // vertical field of view [deg]
constexpr int kColormapSize = 256;

Rgb8 FromUnit(double r, double g, double b) {
  auto c = [](double v) {
    return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
  };
  return {c(r), c(g), c(b)};
}

void ToUnit(Rgb8 c, double out[3]) {
  out[0] = c.r / 255.0;
  out[1] = c.g / 255.0;
  out[2] = c.b / 255.0;
}

Rgb8 FromHsv(double h, double s, double v) {
  h = (h - std::floor(h)) * 6.0;
  const int i = static_cast<int>(h) % 6;
  const double f = h - std::floor(h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  switch (i) {
    case 0:
      return FromUnit(v, t, p);
    case 1:
      return FromUnit(q, v, p);
    case 2:
      return FromUnit(p, v, t);
    case 3:
      return FromUnit(p, q, v);
    case 4:
      return FromUnit(t, p, v);
    default:
      return FromUnit(v, p, q);
  }
}

// Direction from the focal point to the camera, and the view-up vector, of a base view.
void ViewDirection(CameraView view, double azimuth_offset_deg, Vec3& dir, Vec3& up) {
  double az = -55.0, el = 28.0;
  switch (view) {
    case CameraView::kIso:
    case CameraView::kOrbit:
      break;
    case CameraView::kFront:
      az = -90.0;
      el = 6.0;
      break;
    case CameraView::kSide:
      az = 0.0;
      el = 6.0;
      break;
    case CameraView::kTop:
      dir = Vec3(0, 0, 1);
      up = Vec3(-std::sin(azimuth_offset_deg * kDegree), std::cos(azimuth_offset_deg * kDegree), 0);
      return;
  }
  az += azimuth_offset_deg;
  dir = Vec3(std::cos(el * kDegree) * std::cos(az * kDegree),
             std::cos(el * kDegree) * std::sin(az * kDegree), std::sin(el * kDegree));
  up = Vec3(0, 0, 1);
}

const char* ValueTitle(ColorBy c) {
  switch (c) {
    case ColorBy::kDamage:
      return "damage [-]";
    case ColorBy::kVelocity:
      return "speed [m/s]";
    case ColorBy::kPlastic:
      return "plastic [-]";
    default:
      return "";
  }
}

}  // namespace

const char* ToString(ColorBy c) {
  switch (c) {
    case ColorBy::kFragment:
      return "fragment";
    case ColorBy::kDamage:
      return "damage";
    case ColorBy::kVelocity:
      return "velocity";
    case ColorBy::kMember:
      return "member";
    case ColorBy::kPlastic:
      return "plastic";
  }
  return "?";
}

const char* ToString(CameraView c) {
  switch (c) {
    case CameraView::kIso:
      return "iso";
    case CameraView::kFront:
      return "front";
    case CameraView::kSide:
      return "side";
    case CameraView::kTop:
      return "top";
    case CameraView::kOrbit:
      return "orbit";
  }
  return "?";
}

std::optional<ColorBy> ParseColorBy(std::string_view s) {
  for (ColorBy c : {ColorBy::kFragment, ColorBy::kDamage, ColorBy::kVelocity, ColorBy::kMember,
                    ColorBy::kPlastic}) {
    if (s == ToString(c)) return c;
  }
  return std::nullopt;
}

std::optional<CameraView> ParseCameraView(std::string_view s) {
  for (CameraView c : {CameraView::kIso, CameraView::kFront, CameraView::kSide, CameraView::kTop,
                       CameraView::kOrbit}) {
    if (s == ToString(c)) return c;
  }
  return std::nullopt;
}

Rgb8 StandingColor() { return {158, 158, 158}; }
Rgb8 RemovedColor() { return {230, 0, 230}; }
Rgb8 BackgroundColor() { return {232, 238, 245}; }

Rgb8 FragmentColor(int slot) {
  // Golden-ratio hue steps never repeat; saturation and value cycle so that neighbours in hue
  // still differ. All are far from grey.
  // Hues between 0.76 and 0.94 (purple to magenta) are left out: magenta marks removed elements.
  double hue = 0.02 + 0.6180339887498949 * slot;
  hue = 0.82 * (hue - std::floor(hue));
  if (hue >= 0.76) hue += 0.18;
  const double sat[3] = {0.85, 0.65, 0.95};
  const double val[4] = {0.95, 0.75, 0.85, 0.62};
  return FromHsv(hue, sat[slot % 3], val[(slot / 3) % 4]);
}

Rgb8 MemberColor(int member_kind) {
  switch (member_kind) {
    case 0:
      return {70, 110, 185};  // column
    case 1:
      return {225, 140, 40};  // beam
    case 2:
      return {120, 175, 90};  // slab
    default:
      return StandingColor();
  }
}

struct CollapseRenderer::Impl {
  CollapseModel model;
  CollapseStyle style;
  OffscreenContext context;
  std::size_t num_nodes = 0, num_elements = 0;
  // Node -> incident elements (CSR), for node values of element quantities.
  std::vector<std::int32_t> incident_start, incident;

  vtkNew<vtkRenderer> renderer;
  vtkNew<vtkPoints> points;
  vtkNew<vtkPolyData> spheres;
  vtkNew<vtkFloatArray> radii;
  vtkNew<vtkUnsignedCharArray> node_colors;
  vtkNew<vtkPointGaussianMapper> sphere_mapper;
  vtkNew<vtkActor> sphere_actor;

  vtkNew<vtkPolyData> lines;
  vtkNew<vtkCellArray> line_cells;
  vtkNew<vtkIdTypeArray> line_offsets, line_connectivity;
  vtkNew<vtkUnsignedCharArray> element_colors;
  vtkNew<vtkPolyDataMapper> line_mapper;
  vtkNew<vtkActor> line_actor;

  vtkNew<vtkPlaneSource> ground;
  vtkNew<vtkPolyDataMapper> ground_mapper;
  vtkNew<vtkActor> ground_actor;

  vtkNew<vtkPolyDataMapper> removed_mapper;
  vtkNew<vtkActor> removed_actor;
  vtkNew<vtkTextActor> removed_label;

  vtkNew<vtkTextActor> time_label;
  vtkNew<vtkLookupTable> legend_table;
  vtkNew<vtkScalarBarActor> legend;
  std::vector<Rgb8> colormap;  // kColormapSize entries over [value_min, value_max]

  // Camera framing
  Vec3 center = Vec3::Zero();
  double bounds[6] = {0, 0, 0, 0, 0, 0};
  double distance = 1;
  double orbit_deg = 0;

  // Fragment colour slots, kept from frame to frame: a fragment keeps its colour while it keeps
  // its lowest node index.
  std::unordered_map<int, int> slot_of_min_node;
  std::vector<int> fragment_slots;
  std::vector<int> min_node;
  std::vector<char> slot_used;

  std::vector<float> node_value;
  std::vector<std::int32_t> intact_list;  // elements drawn in the current frame

  Impl(CollapseModel m, const CollapseStyle& s)
      : model(std::move(m)), style(s), context(s.width, s.height) {}

  Rgb8 MapValue(double v) const {
    const double lo = style.value_min, hi = style.value_max;
    double t = hi > lo ? (v - lo) / (hi - lo) : 0.0;
    if (!std::isfinite(t)) t = 0;
    const int i = std::clamp(static_cast<int>(t * (kColormapSize - 1) + 0.5), 0, kColormapSize - 1);
    return colormap[i];
  }

  void Validate() const;
  void BuildAdjacency();
  void BuildScene();
  void BuildLegend();
  void FitCamera();
  void PlaceCamera();
  void ColorFragments(const CollapseFrame& f, std::span<const std::int32_t> intact);
};

void CollapseRenderer::Impl::Validate() const {
  const std::size_t n = model.initial_position.size();
  if (model.radius.size() != n) throw std::invalid_argument("CollapseModel: radius size != nodes");
  if (model.connectivity.size() % 2 != 0) {
    throw std::invalid_argument("CollapseModel: connectivity size is odd");
  }
  const std::size_t e = model.connectivity.size() / 2;
  for (std::int32_t v : model.connectivity) {
    if (v < 0 || static_cast<std::size_t>(v) >= n) {
      throw std::invalid_argument("CollapseModel: connectivity index out of range");
    }
  }
  if (!model.node_kind.empty() && model.node_kind.size() != n) {
    throw std::invalid_argument("CollapseModel: node_kind size != nodes");
  }
  if (!model.element_kind.empty() && model.element_kind.size() != e) {
    throw std::invalid_argument("CollapseModel: element_kind size != elements");
  }
  if (!model.removed.empty() && model.removed.size() != e) {
    throw std::invalid_argument("CollapseModel: removed size != elements");
  }
  if (!(style.value_max >= style.value_min)) {
    throw std::invalid_argument("CollapseStyle: value_max < value_min");
  }
}

void CollapseRenderer::Impl::BuildAdjacency() {
  incident_start.assign(num_nodes + 1, 0);
  for (std::int32_t v : model.connectivity) ++incident_start[v + 1];
  for (std::size_t i = 0; i < num_nodes; ++i) incident_start[i + 1] += incident_start[i];
  incident.resize(model.connectivity.size());
  std::vector<std::int32_t> fill(incident_start.begin(), incident_start.end() - 1);
  for (std::size_t e = 0; e < num_elements; ++e) {
    incident[fill[model.connectivity[2 * e]]++] = static_cast<std::int32_t>(e);
    incident[fill[model.connectivity[2 * e + 1]]++] = static_cast<std::int32_t>(e);
  }
}

void CollapseRenderer::Impl::BuildScene() {
  vtkGenericOpenGLRenderWindow* window = context.Window();
  window->AddRenderer(renderer);
  double bg_top[3], bg_bottom[3] = {0.97, 0.97, 0.96};
  ToUnit(BackgroundColor(), bg_top);
  renderer->SetBackground(bg_bottom);
  renderer->SetBackground2(bg_top);
  renderer->GradientBackgroundOn();
  if (style.antialias) renderer->UseFXAAOn();

  // Spheres
  points->SetDataTypeToFloat();
  points->SetNumberOfPoints(static_cast<vtkIdType>(num_nodes));
  radii->SetName("radius");
  radii->SetNumberOfValues(static_cast<vtkIdType>(num_nodes));
  for (std::size_t i = 0; i < num_nodes; ++i) {
    radii->SetValue(static_cast<vtkIdType>(i), static_cast<float>(model.radius[i]));
    const Vec3& p = model.initial_position[i];
    points->SetPoint(static_cast<vtkIdType>(i), p.x(), p.y(), p.z());
  }
  node_colors->SetName("color");
  node_colors->SetNumberOfComponents(3);
  node_colors->SetNumberOfTuples(static_cast<vtkIdType>(num_nodes));
  spheres->SetPoints(points);
  spheres->GetPointData()->AddArray(radii);
  spheres->GetPointData()->SetScalars(node_colors);
  sphere_mapper->SetInputData(spheres);
  sphere_mapper->SetScaleArray("radius");
  sphere_mapper->SetScaleFactor(1.0);
  sphere_mapper->EmissiveOff();
  sphere_mapper->SetSplatShaderCode(kSphereSplatShader);
  sphere_mapper->SetTriangleScale(1.0f);
  sphere_mapper->SetScalarModeToUsePointData();
  sphere_mapper->SetColorModeToDirectScalars();
  sphere_mapper->ScalarVisibilityOn();
  sphere_actor->SetMapper(sphere_mapper);
  sphere_actor->GetProperty()->SetAmbient(0.0);
  sphere_actor->GetProperty()->SetDiffuse(1.0);
  renderer->AddActor(sphere_actor);

  // Lines sharing the sphere points
  line_cells->SetData(line_offsets, line_connectivity);
  lines->SetPoints(points);
  lines->SetLines(line_cells);
  element_colors->SetName("color");
  element_colors->SetNumberOfComponents(3);
  lines->GetCellData()->SetScalars(element_colors);
  line_mapper->SetInputData(lines);
  line_mapper->SetScalarModeToUseCellData();
  line_mapper->SetColorModeToDirectScalars();
  line_mapper->ScalarVisibilityOn();
  line_actor->SetMapper(line_mapper);
  line_actor->GetProperty()->SetLineWidth(style.line_width);
  line_actor->GetProperty()->LightingOff();
  renderer->AddActor(line_actor);

  // Ground plane: three times the footprint, just below the lowest point (or z = 0).
  const double dx = bounds[1] - bounds[0], dy = bounds[3] - bounds[2];
  const double extent = 1.5 * std::max({dx, dy, 1.0});
  const double cx = 0.5 * (bounds[0] + bounds[1]), cy = 0.5 * (bounds[2] + bounds[3]);
  const double gz = bounds[4] - 1e-3 * extent;
  ground->SetOrigin(cx - extent, cy - extent, gz);
  ground->SetPoint1(cx + extent, cy - extent, gz);
  ground->SetPoint2(cx - extent, cy + extent, gz);
  ground_mapper->SetInputConnection(ground->GetOutputPort());
  ground_actor->SetMapper(ground_mapper);
  ground_actor->GetProperty()->SetColor(0.80, 0.78, 0.73);
  ground_actor->GetProperty()->SetAmbient(0.75);
  ground_actor->GetProperty()->SetDiffuse(0.35);
  renderer->AddActor(ground_actor);

  // Elements removed by the protocol: thick marks at their original place, with a label.
  if (!model.removed.empty()) {
    vtkNew<vtkPoints> rp;
    vtkNew<vtkCellArray> rc;
    Vec3 top(0, 0, -kInf);
    for (std::size_t e = 0; e < num_elements; ++e) {
      if (!model.removed[e]) continue;
      const Vec3& a = model.initial_position[model.connectivity[2 * e]];
      const Vec3& b = model.initial_position[model.connectivity[2 * e + 1]];
      const vtkIdType ids[2] = {rp->InsertNextPoint(a.data()), rp->InsertNextPoint(b.data())};
      rc->InsertNextCell(2, ids);
      for (const Vec3* p : {&a, &b}) {
        if (p->z() > top.z()) top = *p;
      }
    }
    if (rc->GetNumberOfCells() > 0) {
      vtkNew<vtkPolyData> rpoly;
      rpoly->SetPoints(rp);
      rpoly->SetLines(rc);
      removed_mapper->SetInputData(rpoly);
      removed_actor->SetMapper(removed_mapper);
      double c[3];
      ToUnit(RemovedColor(), c);
      removed_actor->GetProperty()->SetColor(c);
      removed_actor->GetProperty()->SetLineWidth(std::max(4.0f, 3 * style.line_width));
      removed_actor->GetProperty()->LightingOff();
      renderer->AddActor(removed_actor);
      removed_label->SetInput("removed column");
      removed_label->GetPositionCoordinate()->SetCoordinateSystemToWorld();
      const double lift = 2.5 * *std::max_element(model.radius.begin(), model.radius.end());
      removed_label->GetPositionCoordinate()->SetValue(top.x(), top.y(), top.z() + lift);
      vtkTextProperty* tp = removed_label->GetTextProperty();
      detail::StyleText(tp, std::max(11, style.height / 45), true);
      tp->SetColor(c);
      tp->SetJustificationToCentered();
      tp->SetVerticalJustificationToBottom();
      renderer->AddActor2D(removed_label);
    }
  }

  // Time label, top left
  time_label->SetInput("t = 0 s");
  vtkTextProperty* tp = time_label->GetTextProperty();
  detail::StyleText(tp, std::max(12, style.height / 30));
  tp->SetVerticalJustificationToTop();
  tp->SetJustificationToLeft();
  time_label->SetDisplayPosition(std::max(8, style.width / 80),
                                 style.height - std::max(8, style.height / 60));
  renderer->AddActor2D(time_label);

  BuildLegend();
}

void CollapseRenderer::Impl::BuildLegend() {
  // Continuous colour map (diverging blue - grey - red) shared by damage, speed and plastic.
  vtkNew<vtkColorTransferFunction> ctf;
  ctf->SetColorSpaceToDiverging();
  ctf->AddRGBPoint(0.0, 0.23, 0.30, 0.75);
  ctf->AddRGBPoint(1.0, 0.71, 0.02, 0.15);
  colormap.resize(kColormapSize);
  for (int i = 0; i < kColormapSize; ++i) {
    double c[3];
    ctf->GetColor(static_cast<double>(i) / (kColormapSize - 1), c);
    colormap[i] = FromUnit(c[0], c[1], c[2]);
  }
  if (!style.legend) return;

  std::vector<std::pair<std::string, Rgb8>> entries;
  const bool continuous = style.color == ColorBy::kDamage || style.color == ColorBy::kVelocity ||
                          style.color == ColorBy::kPlastic;
  if (continuous) {
    legend_table->SetNumberOfTableValues(kColormapSize);
    for (int i = 0; i < kColormapSize; ++i) {
      legend_table->SetTableValue(i, colormap[i].r / 255.0, colormap[i].g / 255.0,
                                  colormap[i].b / 255.0, 1.0);
    }
    const double hi = style.value_max > style.value_min ? style.value_max : style.value_min + 1;
    legend_table->SetRange(style.value_min, hi);
    legend->SetTitle(ValueTitle(style.color));
    legend->SetNumberOfLabels(5);
    legend->SetLabelFormat("%-#6.3g");
  } else {
    if (style.color == ColorBy::kFragment) {
      entries = {{"standing structure", StandingColor()},
                 {"fragment 1", FragmentColor(0)},
                 {"fragment 2", FragmentColor(1)},
                 {"fragment 3 ...", FragmentColor(2)}};
    } else {
      auto member = [](MemberKind k) {
        return std::pair{std::string(ToString(k)), MemberColor(static_cast<int>(k))};
      };
      entries = {member(MemberKind::kColumn), member(MemberKind::kBeam), member(MemberKind::kSlab)};
      if (!model.node_kind.empty() && std::any_of(model.node_kind.begin(), model.node_kind.end(),
                                                  [](auto k) { return k < 0; })) {
        entries.push_back({"other", MemberColor(-1)});
      }
      if (model.node_kind.empty()) entries = {{"(no member kinds)", MemberColor(-1)}};
    }
    legend_table->IndexedLookupOn();
    legend_table->SetNumberOfTableValues(static_cast<vtkIdType>(entries.size()));
    for (std::size_t i = 0; i < entries.size(); ++i) {
      const Rgb8 c = entries[i].second;
      legend_table->SetTableValue(static_cast<vtkIdType>(i), c.r / 255.0, c.g / 255.0, c.b / 255.0,
                                  1.0);
      legend_table->SetAnnotation(vtkVariant(static_cast<int>(i)), entries[i].first);
    }
    legend->SetTitle(style.color == ColorBy::kFragment ? "fragments" : "member");
    legend->DrawAnnotationsOn();
    legend->SetDrawNanAnnotation(false);
  }
  legend->SetLookupTable(legend_table);
  legend->SetOrientationToVertical();
  legend->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  legend->GetPositionCoordinate()->SetValue(continuous ? 0.90 : 0.86, 0.15);
  legend->SetWidth(continuous ? 0.08 : 0.13);
  legend->SetHeight(0.7);
  legend->SetMaximumWidthInPixels(std::max(60, style.width / 9));
  legend->SetBarRatio(continuous ? 0.3 : 0.25);
  legend->UnconstrainedFontSizeOn();
  const int font = std::max(10, style.height / 48);
  detail::StyleText(legend->GetTitleTextProperty(), font, true);
  detail::StyleText(legend->GetLabelTextProperty(), font);
  detail::StyleText(legend->GetAnnotationTextProperty(), font);
  renderer->AddActor2D(legend);
}

void CollapseRenderer::Impl::FitCamera() {
  // Bounds of the initial configuration with the spheres, down to the ground.
  for (int k = 0; k < 3; ++k) {
    bounds[2 * k] = kInf;
    bounds[2 * k + 1] = -kInf;
  }
  for (std::size_t i = 0; i < num_nodes; ++i) {
    const Vec3& p = model.initial_position[i];
    const double r = model.radius[i];
    for (int k = 0; k < 3; ++k) {
      bounds[2 * k] = std::min(bounds[2 * k], p[k] - r);
      bounds[2 * k + 1] = std::max(bounds[2 * k + 1], p[k] + r);
    }
  }
  if (num_nodes == 0) {
    for (int k = 0; k < 3; ++k) {
      bounds[2 * k] = -1;
      bounds[2 * k + 1] = 1;
    }
  }
  bounds[4] = std::min(bounds[4], 0.0);  // the ground is at z = 0 unless the model is lower
  for (int k = 0; k < 3; ++k) center[k] = 0.5 * (bounds[2 * k] + bounds[2 * k + 1]);

  // Distance at which every corner of the bounds fits the view (perspective, with a margin);
  // for the orbit camera the largest over a full turn so that the zoom stays constant.
  const double tan_v = std::tan(0.5 * kViewAngle * kDegree);
  const double aspect = static_cast<double>(style.width) / style.height;
  // Keep the right edge free for the legend.
  const double tan_h = tan_v * aspect * (style.legend ? 0.74 : 0.95);
  const int samples = style.camera == CameraView::kOrbit ? 72 : 1;
  distance = 0;
  for (int s = 0; s < samples; ++s) {
    Vec3 dir, up;
    ViewDirection(style.camera, 360.0 * s / samples, dir, up);
    const Vec3 right = up.cross(dir).normalized();
    const Vec3 true_up = dir.cross(right);
    for (int c = 0; c < 8; ++c) {
      const Vec3 corner(bounds[c & 1], bounds[2 + ((c >> 1) & 1)], bounds[4 + ((c >> 2) & 1)]);
      const Vec3 d = corner - center;
      const double z = d.dot(dir);
      distance = std::max(
          {distance, z + std::abs(d.dot(right)) / tan_h, z + std::abs(d.dot(true_up)) / tan_v});
    }
  }
  distance *= 1.06;
  if (!(distance > 0)) distance = 10;
}

void CollapseRenderer::Impl::PlaceCamera() {
  Vec3 dir, up;
  ViewDirection(style.camera, style.camera == CameraView::kOrbit ? orbit_deg : 0.0, dir, up);
  vtkCamera* camera = renderer->GetActiveCamera();
  camera->SetViewAngle(kViewAngle);
  camera->SetFocalPoint(center.data());
  const Vec3 pos = center + distance * dir;
  camera->SetPosition(pos.data());
  camera->SetViewUp(up.data());
  camera->OrthogonalizeViewUp();
  renderer->ResetCameraClippingRange();
}

void CollapseRenderer::Impl::ColorFragments(const CollapseFrame& f,
                                            std::span<const std::int32_t> intact) {
  const std::size_t count =
      f.fragment.empty()
          ? 0
          : static_cast<std::size_t>(*std::max_element(f.fragment.begin(), f.fragment.end()) + 1);
  min_node.assign(count, INT_MAX);
  for (std::size_t i = 0; i < f.fragment.size(); ++i) {
    const int c = f.fragment[i];
    if (c >= 0) min_node[c] = std::min(min_node[c], static_cast<int>(i));
  }
  fragment_slots.assign(count, -1);
  // Components in order of their lowest node, so that the assignment is deterministic.
  std::vector<int> order;
  for (std::size_t c = 0; c < count; ++c) {
    const bool standing = c < f.standing.size() && f.standing[c] != 0;
    if (!standing && min_node[c] != INT_MAX) order.push_back(static_cast<int>(c));
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) { return min_node[a] < min_node[b]; });
  slot_used.assign(order.size() + slot_of_min_node.size() + 1, 0);
  std::unordered_map<int, int> next_map;
  std::vector<int> unassigned;
  for (int c : order) {  // keep previous slots
    auto it = slot_of_min_node.find(min_node[c]);
    if (it != slot_of_min_node.end() && it->second < static_cast<int>(slot_used.size()) &&
        !slot_used[it->second]) {
      fragment_slots[c] = it->second;
      slot_used[it->second] = 1;
    } else {
      unassigned.push_back(c);
    }
  }
  int next_free = 0;
  for (int c : unassigned) {
    while (next_free < static_cast<int>(slot_used.size()) && slot_used[next_free]) ++next_free;
    if (next_free >= static_cast<int>(slot_used.size())) slot_used.push_back(0);
    fragment_slots[c] = next_free;
    slot_used[next_free] = 1;
  }
  for (int c : order) next_map[min_node[c]] = fragment_slots[c];
  slot_of_min_node = std::move(next_map);

  auto node_color = [&](std::size_t i) {
    const int c = f.fragment.empty() ? -1 : f.fragment[i];
    if (c < 0 || fragment_slots[c] < 0) return StandingColor();
    return FragmentColor(fragment_slots[c]);
  };
  unsigned char* nc = node_colors->GetPointer(0);
  for (std::size_t i = 0; i < num_nodes; ++i) {
    const Rgb8 c = node_color(i);
    nc[3 * i] = c.r;
    nc[3 * i + 1] = c.g;
    nc[3 * i + 2] = c.b;
  }
  unsigned char* ec = element_colors->GetPointer(0);
  for (std::size_t k = 0; k < intact.size(); ++k) {
    const std::int32_t n0 = model.connectivity[2 * intact[k]];
    std::copy_n(nc + 3 * n0, 3, ec + 3 * k);
  }
}

CollapseRenderer::CollapseRenderer(CollapseModel model, const CollapseStyle& style)
    : impl_(std::make_unique<Impl>(std::move(model), style)) {
  Impl& m = *impl_;
  m.num_nodes = m.model.initial_position.size();
  m.num_elements = m.model.connectivity.size() / 2;
  m.Validate();
  m.BuildAdjacency();
  m.FitCamera();
  m.BuildScene();
  m.PlaceCamera();
}

CollapseRenderer::~CollapseRenderer() = default;

void CollapseRenderer::SetOrbitAngle(double degrees) {
  impl_->orbit_deg = degrees;
  impl_->PlaceCamera();
}

const std::vector<int>& CollapseRenderer::FragmentSlots() const { return impl_->fragment_slots; }
const CollapseStyle& CollapseRenderer::Style() const { return impl_->style; }

void CollapseRenderer::Render(const CollapseFrame& f, Image& image) {
  Impl& m = *impl_;
  const std::size_t n = m.num_nodes, ne = m.num_elements;
  auto check = [](std::size_t got, std::size_t want, bool required, const char* what) {
    if ((required || got != 0) && got != want) {
      throw std::invalid_argument(std::string("CollapseFrame: ") + what + " has " +
                                  std::to_string(got) + " entries, expected " +
                                  std::to_string(want));
    }
  };
  check(f.position.size(), n, true, "position");
  check(f.failure_time.size(), ne, false, "failure_time");
  check(f.velocity.size(), n, m.style.color == ColorBy::kVelocity, "velocity");
  check(f.fragment.size(), n, false, "fragment");
  const bool element_scheme =
      m.style.color == ColorBy::kDamage || m.style.color == ColorBy::kPlastic;
  check(f.element_value.size(), ne, element_scheme, "element_value");

  // Positions
  float* pts = static_cast<float*>(m.points->GetVoidPointer(0));
  for (std::size_t i = 0; i < n; ++i) {
    pts[3 * i] = static_cast<float>(f.position[i].x());
    pts[3 * i + 1] = static_cast<float>(f.position[i].y());
    pts[3 * i + 2] = static_cast<float>(f.position[i].z());
  }
  m.points->Modified();

  // Intact elements as line cells
  std::vector<std::int32_t>& intact_list = m.intact_list;
  intact_list.clear();
  for (std::size_t e = 0; e < ne; ++e) {
    if (f.failure_time.empty() || f.failure_time[e] > f.time) {
      intact_list.push_back(static_cast<std::int32_t>(e));
    }
  }
  const auto ni = static_cast<vtkIdType>(intact_list.size());
  m.line_offsets->SetNumberOfValues(ni + 1);
  m.line_connectivity->SetNumberOfValues(2 * ni);
  vtkIdType* off = m.line_offsets->GetPointer(0);
  vtkIdType* con = m.line_connectivity->GetPointer(0);
  for (vtkIdType k = 0; k < ni; ++k) {
    off[k] = 2 * k;
    con[2 * k] = m.model.connectivity[2 * intact_list[k]];
    con[2 * k + 1] = m.model.connectivity[2 * intact_list[k] + 1];
  }
  off[ni] = 2 * ni;
  m.line_offsets->Modified();
  m.line_connectivity->Modified();
  m.line_cells->SetData(m.line_offsets, m.line_connectivity);
  m.element_colors->SetNumberOfTuples(ni);

  // Colours
  unsigned char* nc = m.node_colors->GetPointer(0);
  unsigned char* ec = m.element_colors->GetPointer(0);
  auto put = [](unsigned char* dst, Rgb8 c) {
    dst[0] = c.r;
    dst[1] = c.g;
    dst[2] = c.b;
  };
  switch (m.style.color) {
    case ColorBy::kFragment:
      m.ColorFragments(f, intact_list);
      break;
    case ColorBy::kMember:
      for (std::size_t i = 0; i < n; ++i) {
        put(nc + 3 * i, MemberColor(m.model.node_kind.empty() ? -1 : m.model.node_kind[i]));
      }
      for (vtkIdType k = 0; k < ni; ++k) {
        put(ec + 3 * k,
            MemberColor(m.model.element_kind.empty() ? -1 : m.model.element_kind[intact_list[k]]));
      }
      break;
    case ColorBy::kVelocity: {
      m.node_value.resize(n);
      for (std::size_t i = 0; i < n; ++i) {
        m.node_value[i] = static_cast<float>(f.velocity[i].norm());
        put(nc + 3 * i, m.MapValue(m.node_value[i]));
      }
      for (vtkIdType k = 0; k < ni; ++k) {
        const std::int32_t e = intact_list[k];
        put(ec + 3 * k, m.MapValue(0.5 * (m.node_value[m.model.connectivity[2 * e]] +
                                          m.node_value[m.model.connectivity[2 * e + 1]])));
      }
      break;
    }
    case ColorBy::kDamage:
    case ColorBy::kPlastic: {
      // Node value: the largest over its elements; for damage a failed element counts as 1.
      const bool damage = m.style.color == ColorBy::kDamage;
      for (std::size_t i = 0; i < n; ++i) {
        float v = 0;
        for (std::int32_t j = m.incident_start[i]; j < m.incident_start[i + 1]; ++j) {
          const std::int32_t e = m.incident[j];
          float ev = f.element_value[e];
          if (damage && !f.failure_time.empty() && !(f.failure_time[e] > f.time)) ev = 1.0f;
          if (std::isfinite(ev)) v = std::max(v, ev);
        }
        put(nc + 3 * i, m.MapValue(v));
      }
      for (vtkIdType k = 0; k < ni; ++k)
        put(ec + 3 * k, m.MapValue(f.element_value[intact_list[k]]));
      break;
    }
  }
  m.node_colors->Modified();
  m.element_colors->Modified();
  m.spheres->Modified();
  m.lines->Modified();

  char label[256];
  std::snprintf(label, sizeof label, "t = %.3f s%s%s", f.time, f.caption.empty() ? "" : "\n",
                f.caption.c_str());
  m.time_label->SetInput(label);
  m.renderer->ResetCameraClippingRange();
  m.context.RenderTo(image);
}

std::array<double, 2> CollapseRenderer::Project(const Vec3& p) const {
  vtkRenderer* r = impl_->renderer;
  r->SetWorldPoint(p.x(), p.y(), p.z(), 1.0);
  r->WorldToDisplay();
  double d[3];
  r->GetDisplayPoint(d);
  return {d[0], impl_->style.height - d[1]};
}

}  // namespace rubble::render
