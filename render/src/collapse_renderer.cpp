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
#include <vtkRenderStepsPass.h>
#include <vtkRenderer.h>
#include <vtkSSAOPass.h>
#include <vtkScalarBarActor.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkVariant.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

#include "rubble/engine/adjacency.hpp"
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
    case CameraView::kFollow:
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
    case ColorBy::kCause:
      return "cause";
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
    case CameraView::kFollow:
      return "follow";
  }
  return "?";
}

const char* ToString(MemberStyle m) { return m == MemberStyle::kSolid ? "solid" : "line"; }

std::optional<MemberStyle> ParseMemberStyle(std::string_view s) {
  for (MemberStyle m : {MemberStyle::kSolid, MemberStyle::kLine}) {
    if (s == ToString(m)) return m;
  }
  return std::nullopt;
}

std::optional<ColorBy> ParseColorBy(std::string_view s) {
  for (ColorBy c : {ColorBy::kFragment, ColorBy::kDamage, ColorBy::kVelocity, ColorBy::kMember,
                    ColorBy::kPlastic, ColorBy::kCause}) {
    if (s == ToString(c)) return c;
  }
  return std::nullopt;
}

std::optional<CameraView> ParseCameraView(std::string_view s) {
  for (CameraView c : {CameraView::kIso, CameraView::kFront, CameraView::kSide, CameraView::kTop,
                       CameraView::kOrbit, CameraView::kFollow}) {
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

Rgb8 CauseColor(int failure_cause) {
  switch (failure_cause) {
    case 1:
      return {215, 48, 39};  // tension
    case 2:
      return {69, 117, 180};  // compression
    case 3:
      return {250, 170, 30};  // rotation
    case 4:
      return RemovedColor();
    default:
      return StandingColor();
  }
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
  // Node -> incident elements (CSR, entries element << 1 | end), for node values of element
  // quantities and for the spheres of loose nodes.
  NodeElementAdjacency adjacency;
  // Solid members: section per element, slab cells (4 nodes around, 4 elements), and per frame
  // the elements drawn as boxes.
  std::vector<float> depth, width;
  std::vector<std::array<std::int32_t, 4>> cell_nodes, cell_elements;
  std::vector<std::uint8_t> intact_flag, in_intact_cell;
  std::vector<std::int32_t> box_list;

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

  vtkNew<vtkPoints> box_points;
  vtkNew<vtkPolyData> boxes;
  vtkNew<vtkCellArray> box_cells;
  vtkNew<vtkIdTypeArray> box_offsets, box_connectivity;
  vtkNew<vtkUnsignedCharArray> box_colors;
  vtkNew<vtkPolyDataMapper> box_mapper;
  vtkNew<vtkActor> box_actor;

  vtkNew<vtkPolyData> panels;
  vtkNew<vtkCellArray> panel_cells;
  vtkNew<vtkIdTypeArray> panel_offsets, panel_connectivity;
  vtkNew<vtkPolyDataMapper> panel_mapper;
  vtkNew<vtkActor> panel_actor;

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
  std::vector<LegendEntry> legend_entries;
  std::string legend_title;
  int fragment_count = 0;

  // Camera framing
  Vec3 center = Vec3::Zero();
  double bounds[6] = {0, 0, 0, 0, 0, 0};
  double distance = 1;
  double orbit_deg = 0;
  bool follow_started = false;
  double follow_bounds[6] = {0, 0, 0, 0, 0, 0};  // kFollow: smoothed box of the frames so far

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
  void BuildSolids();
  void BuildScene();
  void BuildLegend();
  void SetLegend(const std::vector<LegendEntry>& entries, const std::string& title);
  void FitCamera(const double box[6]);
  void FollowFrame(std::span<const Vec3> position);
  void PlaceCamera();
  void ColorFragments(const CollapseFrame& f, std::span<const std::int32_t> intact);
  void UpdateSolids(const CollapseFrame& f);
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
  for (const auto* v : {&model.element_depth, &model.element_width}) {
    if (!v->empty() && v->size() != e) {
      throw std::invalid_argument("CollapseModel: element_depth/width size != elements");
    }
  }
  if (!model.element_cause.empty() && model.element_cause.size() != e) {
    throw std::invalid_argument("CollapseModel: element_cause size != elements");
  }
  if (!(style.value_max >= style.value_min)) {
    throw std::invalid_argument("CollapseStyle: value_max < value_min");
  }
}

void CollapseRenderer::Impl::BuildAdjacency() {
  adjacency = BuildNodeElementAdjacency(num_nodes, num_elements, [&](std::size_t e, int end) {
    return model.connectivity[2 * e + static_cast<std::size_t>(end)];
  });
}

void CollapseRenderer::Impl::BuildSolids() {
  // Sections: given, else the smaller sphere diameter of the two ends.
  depth.resize(num_elements);
  width.resize(num_elements);
  for (std::size_t e = 0; e < num_elements; ++e) {
    const double r = std::min(model.radius[model.connectivity[2 * e]],
                              model.radius[model.connectivity[2 * e + 1]]);
    depth[e] = model.element_depth.empty() ? static_cast<float>(2 * r) : model.element_depth[e];
    width[e] = model.element_width.empty() ? static_cast<float>(2 * r) : model.element_width[e];
  }
  // Slab cells: the 4-cycles a-b-d-c of horizontal floor elements (beam or slab, at least one
  // slab) of the initial configuration. Without member kinds there are no slabs, so no cells.
  if (model.element_kind.empty()) return;
  auto floor_element = [&](std::int32_t e) {
    const int k = model.element_kind[e];
    if (k != static_cast<int>(MemberKind::kBeam) && k != static_cast<int>(MemberKind::kSlab)) {
      return false;
    }
    const Vec3 d = model.initial_position[model.connectivity[2 * e + 1]] -
                   model.initial_position[model.connectivity[2 * e]];
    return std::abs(d.z()) < 0.1 * d.norm();
  };
  // Floor neighbours of each node: (other node, element).
  std::vector<std::vector<std::pair<std::int32_t, std::int32_t>>> nb(num_nodes);
  for (std::size_t e = 0; e < num_elements; ++e) {
    if (!floor_element(static_cast<std::int32_t>(e))) continue;
    const std::int32_t a = model.connectivity[2 * e], b = model.connectivity[2 * e + 1];
    nb[a].push_back({b, static_cast<std::int32_t>(e)});
    nb[b].push_back({a, static_cast<std::int32_t>(e)});
  }
  const auto slab = static_cast<int>(MemberKind::kSlab);
  for (std::int32_t a = 0; a < static_cast<std::int32_t>(num_nodes); ++a) {
    const auto& na = nb[a];
    for (std::size_t i = 0; i < na.size(); ++i) {
      for (std::size_t j = i + 1; j < na.size(); ++j) {
        const auto [b, eab] = na[i];
        const auto [c, eac] = na[j];
        if (b < a || c < a) continue;  // each cell once: from its lowest node
        for (const auto& [d, ebd] : nb[b]) {
          if (d == a || d < a) continue;
          for (const auto& [d2, ecd] : nb[c]) {
            if (d2 != d) continue;
            const std::array<std::int32_t, 4> es = {eab, ebd, ecd, eac};
            if (std::none_of(es.begin(), es.end(),
                             [&](std::int32_t e) { return model.element_kind[e] == slab; })) {
              continue;
            }
            cell_nodes.push_back({a, b, d, c});
            cell_elements.push_back(es);
          }
        }
      }
    }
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
  if (style.ambient_occlusion) {
    vtkNew<vtkRenderStepsPass> steps;
    vtkNew<vtkSSAOPass> ssao;
    const double size =
        std::max({bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4]});
    ssao->SetRadius(0.03 * size);
    ssao->SetBias(0.002 * size);
    ssao->SetKernelSize(32);
    ssao->BlurOn();
    ssao->SetDelegatePass(steps);
    renderer->SetPass(ssao);
  }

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
  line_actor->SetVisibility(style.members == MemberStyle::kLine);
  renderer->AddActor(line_actor);

  // Solid members: boxes (own points, 8 per element, coloured per point) and slab panels (on
  // the sphere points, coloured like the nodes). No normals: the mapper shades each face flat
  // from its screen-space derivatives, both sides lit.
  box_points->SetDataTypeToFloat();
  boxes->SetPoints(box_points);
  box_cells->SetData(box_offsets, box_connectivity);
  boxes->SetPolys(box_cells);
  box_colors->SetName("color");
  box_colors->SetNumberOfComponents(3);
  boxes->GetPointData()->SetScalars(box_colors);
  box_mapper->SetInputData(boxes);
  box_mapper->SetScalarModeToUsePointData();
  box_mapper->SetColorModeToDirectScalars();
  box_mapper->ScalarVisibilityOn();
  box_actor->SetMapper(box_mapper);
  // The headlight alone leaves faces seen edge-on black: a good share of ambient light.
  box_actor->GetProperty()->SetAmbient(0.45);
  box_actor->GetProperty()->SetDiffuse(0.6);
  // Closed boxes with outward faces (UpdateSolids): the back faces need not be rasterised.
  box_actor->GetProperty()->BackfaceCullingOn();
  box_actor->SetVisibility(style.members == MemberStyle::kSolid);
  renderer->AddActor(box_actor);

  panel_cells->SetData(panel_offsets, panel_connectivity);
  panels->SetPoints(points);
  panels->SetPolys(panel_cells);
  panels->GetPointData()->SetScalars(node_colors);
  panel_mapper->SetInputData(panels);
  panel_mapper->SetScalarModeToUsePointData();
  panel_mapper->SetColorModeToDirectScalars();
  panel_mapper->ScalarVisibilityOn();
  panel_actor->SetMapper(panel_mapper);
  panel_actor->GetProperty()->SetAmbient(0.45);
  panel_actor->GetProperty()->SetDiffuse(0.6);
  panel_actor->SetVisibility(style.members == MemberStyle::kSolid && !cell_nodes.empty());
  renderer->AddActor(panel_actor);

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

  const bool continuous = style.color == ColorBy::kDamage || style.color == ColorBy::kVelocity ||
                          style.color == ColorBy::kPlastic;
  std::vector<LegendEntry> entries;  // discrete schemes
  std::string title;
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
    auto entry = [](std::string label, Rgb8 c) { return LegendEntry{std::move(label), c, -1, 0}; };
    if (style.color == ColorBy::kFragment) {
      // Replaced at every frame by the heaviest fragments (ColorFragments).
      entries = {entry("standing structure", StandingColor())};
      title = "fragments";
    } else if (style.color == ColorBy::kCause) {
      entries = {entry("intact", CauseColor(0)), entry("tension", CauseColor(1)),
                 entry("compression", CauseColor(2)), entry("rotation", CauseColor(3))};
      const auto removed = static_cast<std::int8_t>(FailureCause::kRemoved);
      if (std::find(model.element_cause.begin(), model.element_cause.end(), removed) !=
          model.element_cause.end()) {
        entries.push_back(entry("removed", CauseColor(removed)));
      }
      title = "failure cause";
    } else {
      auto member = [&](MemberKind k) {
        return entry(std::string(ToString(k)), MemberColor(static_cast<int>(k)));
      };
      entries = {member(MemberKind::kColumn), member(MemberKind::kBeam), member(MemberKind::kSlab)};
      if (!model.node_kind.empty() && std::any_of(model.node_kind.begin(), model.node_kind.end(),
                                                  [](auto k) { return k < 0; })) {
        entries.push_back(entry("other", MemberColor(-1)));
      }
      if (model.node_kind.empty()) entries = {entry("(no member kinds)", MemberColor(-1))};
      title = "member";
    }
    legend_table->IndexedLookupOn();
    legend->DrawAnnotationsOn();
    legend->SetDrawNanAnnotation(false);
  }
  legend->SetLookupTable(legend_table);
  legend->SetOrientationToVertical();
  legend->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  legend->GetPositionCoordinate()->SetValue(continuous ? 0.90 : 0.77, 0.15);
  legend->SetWidth(continuous ? 0.08 : 0.22);
  legend->SetHeight(0.7);
  legend->SetMaximumWidthInPixels(std::max(60, continuous ? style.width / 9 : style.width / 4));
  legend->SetBarRatio(continuous ? 0.3 : 0.2);
  legend->UnconstrainedFontSizeOn();
  const int font = std::max(10, style.height / 48);
  detail::StyleText(legend->GetTitleTextProperty(), font, true);
  detail::StyleText(legend->GetLabelTextProperty(), font);
  detail::StyleText(legend->GetAnnotationTextProperty(), font);
  renderer->AddActor2D(legend);
  if (!continuous) SetLegend(entries, title);
}

void CollapseRenderer::Impl::SetLegend(const std::vector<LegendEntry>& entries,
                                       const std::string& title) {
  if (!style.legend || (entries == legend_entries && title == legend_title)) return;
  legend_entries = entries;
  legend_title = title;
  // The scalar bar draws the annotations of an indexed table from index 0 at the top.
  const auto n = static_cast<vtkIdType>(entries.size());
  legend_table->ResetAnnotations();
  legend_table->SetNumberOfTableValues(std::max<vtkIdType>(n, 1));
  for (vtkIdType i = 0; i < n; ++i) {
    const LegendEntry& en = entries[static_cast<std::size_t>(i)];
    legend_table->SetTableValue(i, en.color.r / 255.0, en.color.g / 255.0, en.color.b / 255.0, 1.0);
    legend_table->SetAnnotation(vtkVariant(static_cast<int>(i)), en.label);
  }
  legend_table->Modified();
  // Swatches of a constant size: the bar's height follows the number of entries; its top stays.
  const double height = std::min(0.7, 0.03 + 0.09 * static_cast<double>(std::max<vtkIdType>(n, 1)));
  legend->GetPositionCoordinate()->SetValue(0.77, 0.85 - height);
  legend->SetHeight(height);
  legend->SetTitle(title.c_str());
  legend->Modified();
}

void CollapseRenderer::Impl::FitCamera(const double box[6]) {
  for (int k = 0; k < 6; ++k) bounds[k] = box[k];
  bounds[4] = std::min(bounds[4], 0.0);  // the ground is at z = 0 unless the model is lower
  for (int k = 0; k < 3; ++k) center[k] = 0.5 * (bounds[2 * k] + bounds[2 * k + 1]);

  // Distance at which every corner of the bounds fits the view (perspective, with a margin);
  // for the orbit camera the largest over a full turn so that the zoom stays constant.
  const double tan_v = std::tan(0.5 * kViewAngle * kDegree);
  const double aspect = static_cast<double>(style.width) / style.height;
  // Keep the right quarter free for the legend (PlaceCamera shifts the scene left).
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

// Bounds of positions with the spheres (non-finite positions skipped); -1..1 when none.
static void SphereBounds(std::span<const Vec3> position, const std::vector<double>& radius,
                         double box[6]) {
  for (int k = 0; k < 3; ++k) {
    box[2 * k] = kInf;
    box[2 * k + 1] = -kInf;
  }
  for (std::size_t i = 0; i < position.size(); ++i) {
    const Vec3& p = position[i];
    if (!p.allFinite()) continue;
    for (int k = 0; k < 3; ++k) {
      box[2 * k] = std::min(box[2 * k], p[k] - radius[i]);
      box[2 * k + 1] = std::max(box[2 * k + 1], p[k] + radius[i]);
    }
  }
  if (!(box[0] <= box[1])) {
    for (int k = 0; k < 3; ++k) {
      box[2 * k] = -1;
      box[2 * k + 1] = 1;
    }
  }
}

void CollapseRenderer::Impl::FollowFrame(std::span<const Vec3> position) {
  // The box grows at once (nothing leaves the image) and shrinks by a fifth of the difference a
  // frame (no jumps when debris comes to rest or a piece lands).
  double box[6];
  SphereBounds(position, model.radius, box);
  if (!follow_started) {
    std::copy_n(box, 6, follow_bounds);
    follow_started = true;
  } else {
    constexpr double kShrink = 0.2;
    for (int k = 0; k < 3; ++k) {
      double& lo = follow_bounds[2 * k];
      double& hi = follow_bounds[2 * k + 1];
      lo = std::min(box[2 * k], lo + kShrink * (box[2 * k] - lo));
      hi = std::max(box[2 * k + 1], hi + kShrink * (box[2 * k + 1] - hi));
    }
  }
  FitCamera(follow_bounds);
  PlaceCamera();
}

void CollapseRenderer::Impl::PlaceCamera() {
  Vec3 dir, up;
  ViewDirection(style.camera, style.camera == CameraView::kOrbit ? orbit_deg : 0.0, dir, up);
  vtkCamera* camera = renderer->GetActiveCamera();
  camera->SetViewAngle(kViewAngle);
  // With a legend the scene is centred in the left three quarters: it spans 2 % to 76 % of the
  // width (FitCamera fits it into 74 %), the legend from 77 %.
  camera->SetWindowCenter(style.legend ? 0.22 : 0.0, 0.0);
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

  bool any_left_out = false;
  auto node_color = [&](std::size_t i) {
    const int c = f.fragment.empty() ? 0 : f.fragment[i];
    if (c < 0) {
      any_left_out = true;
      return RemovedColor();
    }
    if (f.fragment.empty() || fragment_slots[c] < 0) return StandingColor();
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

  // Legend: the standing structure, the heaviest fragments with their masses and colours, the
  // nodes left out.
  fragment_count = static_cast<int>(order.size());
  std::vector<double> weight(count, 0.0);
  for (std::size_t i = 0; i < f.fragment.size(); ++i) {
    const int c = f.fragment[i];
    if (c >= 0 && f.component_mass.empty()) weight[c] += 1;
  }
  if (!f.component_mass.empty()) {
    for (std::size_t c = 0; c < count && c < f.component_mass.size(); ++c) {
      weight[c] = f.component_mass[c];
    }
  }
  std::vector<int> ranked = order;
  std::stable_sort(ranked.begin(), ranked.end(),
                   [&](int a, int b) { return weight[a] > weight[b]; });
  std::vector<LegendEntry> entries;
  const bool any_standing =
      std::any_of(f.standing.begin(), f.standing.end(), [](std::uint8_t v) { return v != 0; });
  if (any_standing || f.fragment.empty()) {
    entries.push_back({"standing structure", StandingColor(), -1, 0});
  }
  const int named = std::min<int>(static_cast<int>(ranked.size()), style.legend_fragments);
  for (int k = 0; k < named; ++k) {
    const int c = ranked[k];
    char text[96];
    const double w = weight[c];
    if (f.component_mass.empty()) {
      std::snprintf(text, sizeof text, "fragment %d: %.0f nodes", k + 1, w);
    } else if (w >= 1000) {
      std::snprintf(text, sizeof text, "fragment %d: %.3g t", k + 1, w / 1000);
    } else {
      std::snprintf(text, sizeof text, "fragment %d: %.3g kg", k + 1, w);
    }
    entries.push_back({text, FragmentColor(fragment_slots[c]), c, w});
  }
  if (any_left_out) entries.push_back({"removed column", RemovedColor(), -1, 0});
  std::string title =
      std::to_string(fragment_count) + (fragment_count == 1 ? " fragment" : " fragments");
  SetLegend(entries, title);
}

CollapseRenderer::CollapseRenderer(CollapseModel model, const CollapseStyle& style)
    : impl_(std::make_unique<Impl>(std::move(model), style)) {
  Impl& m = *impl_;
  m.num_nodes = m.model.initial_position.size();
  m.num_elements = m.model.connectivity.size() / 2;
  m.Validate();
  m.BuildAdjacency();
  m.BuildSolids();
  double box[6];
  if (m.model.view_bounds) {
    std::copy_n(m.model.view_bounds->data(), 6, box);
  } else {
    SphereBounds(m.model.initial_position, m.model.radius, box);
  }
  m.FitCamera(box);
  m.BuildScene();
  m.PlaceCamera();
}

CollapseRenderer::~CollapseRenderer() = default;

void CollapseRenderer::SetOrbitAngle(double degrees) {
  impl_->orbit_deg = degrees;
  impl_->PlaceCamera();
}

const std::vector<int>& CollapseRenderer::FragmentSlots() const { return impl_->fragment_slots; }
const std::vector<LegendEntry>& CollapseRenderer::Legend() const { return impl_->legend_entries; }
int CollapseRenderer::FragmentCount() const { return impl_->fragment_count; }

std::array<int, 4> CollapseRenderer::LegendBox() const {
  const Impl& m = *impl_;
  if (!m.style.legend) return {0, 0, 0, 0};
  int* p0 = m.legend->GetPositionCoordinate()->GetComputedDisplayValue(m.renderer);
  int* p1 = m.legend->GetPosition2Coordinate()->GetComputedDisplayValue(m.renderer);
  const int x0 = p0[0], y0 = p0[1], x1 = p1[0], y1 = p1[1];
  return {std::min(x0, x1), m.style.height - std::max(y0, y1), std::max(x0, x1),
          m.style.height - std::min(y0, y1)};
}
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
        for (std::int32_t j = m.adjacency.offset[i]; j < m.adjacency.offset[i + 1]; ++j) {
          const std::int32_t e = NodeElementAdjacency::Element(m.adjacency.entry[j]);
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
    case ColorBy::kCause: {
      // Node: the cause of its earliest failed element (grey while all are intact), so broken
      // ends show why they broke; elements: their ends' colours (solid members blend along).
      for (std::size_t i = 0; i < n; ++i) {
        int cause = 0;
        double first = kInf;
        for (std::int32_t j = m.adjacency.offset[i]; j < m.adjacency.offset[i + 1]; ++j) {
          const std::int32_t e = NodeElementAdjacency::Element(m.adjacency.entry[j]);
          if (f.failure_time.empty() || f.failure_time[e] > f.time) continue;
          const int c = m.model.element_cause.empty() ? 0 : m.model.element_cause[e];
          if (c != 0 && f.failure_time[e] < first) {
            first = f.failure_time[e];
            cause = c;
          }
        }
        put(nc + 3 * i, CauseColor(cause));
      }
      for (vtkIdType k = 0; k < ni; ++k) {
        std::copy_n(nc + 3 * m.model.connectivity[2 * intact_list[k]], 3, ec + 3 * k);
      }
      break;
    }
  }
  if (m.style.members == MemberStyle::kSolid) m.UpdateSolids(f);
  if (m.style.camera == CameraView::kFollow) m.FollowFrame(f.position);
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

void CollapseRenderer::Impl::UpdateSolids(const CollapseFrame& f) {
  const std::size_t n = num_nodes, ne = num_elements;
  intact_flag.assign(ne, 0);
  for (std::int32_t e : intact_list) intact_flag[e] = 1;

  // Panels: slab cells whose four elements are intact, on the sphere points.
  in_intact_cell.assign(ne, 0);
  std::vector<vtkIdType> quads;
  quads.reserve(4 * cell_nodes.size());
  for (std::size_t c = 0; c < cell_nodes.size(); ++c) {
    const auto& es = cell_elements[c];
    if (!(intact_flag[es[0]] && intact_flag[es[1]] && intact_flag[es[2]] && intact_flag[es[3]])) {
      continue;
    }
    for (int k = 0; k < 4; ++k) {
      quads.push_back(cell_nodes[c][k]);
      in_intact_cell[es[k]] = 1;
    }
  }
  const auto nq = static_cast<vtkIdType>(quads.size() / 4);
  panel_offsets->SetNumberOfValues(nq + 1);
  panel_connectivity->SetNumberOfValues(4 * nq);
  for (vtkIdType q = 0; q <= nq; ++q) panel_offsets->SetValue(q, 4 * q);
  std::copy(quads.begin(), quads.end(), panel_connectivity->GetPointer(0));
  panel_offsets->Modified();
  panel_connectivity->Modified();
  panel_cells->SetData(panel_offsets, panel_connectivity);
  panels->Modified();

  // Boxes: every intact element but the slab elements of intact panels.
  const auto slab = static_cast<std::int8_t>(MemberKind::kSlab);
  box_list.clear();
  for (std::size_t k = 0; k < intact_list.size(); ++k) {
    const std::int32_t e = intact_list[k];
    if (in_intact_cell[e] && !model.element_kind.empty() && model.element_kind[e] == slab) {
      continue;
    }
    box_list.push_back(static_cast<std::int32_t>(k));
  }
  const auto nb = static_cast<vtkIdType>(box_list.size());
  box_points->SetNumberOfPoints(8 * nb);
  box_colors->SetNumberOfTuples(8 * nb);
  box_offsets->SetNumberOfValues(6 * nb + 1);
  box_connectivity->SetNumberOfValues(24 * nb);
  float* bp = static_cast<float*>(box_points->GetVoidPointer(0));
  unsigned char* bc = box_colors->GetPointer(0);
  vtkIdType* off = box_offsets->GetPointer(0);
  vtkIdType* con = box_connectivity->GetPointer(0);
  const unsigned char* nc = node_colors->GetPointer(0);
  const unsigned char* ec = element_colors->GetPointer(0);
  const bool end_colors = style.color == ColorBy::kCause;
  static constexpr int kFaces[6][4] = {{0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6},
                                       {3, 0, 4, 7}, {0, 3, 2, 1}, {4, 5, 6, 7}};
  for (vtkIdType b = 0; b < nb; ++b) {
    const std::int32_t k = box_list[b];
    const std::int32_t e = intact_list[k];
    const std::int32_t na = model.connectivity[2 * e], nbn = model.connectivity[2 * e + 1];
    const Vec3& pa = f.position[na];
    const Vec3& pb = f.position[nbn];
    Vec3 t = pb - pa;
    const double len = t.norm();
    t = len > 0 && std::isfinite(len) ? Vec3(t / len) : Vec3(1, 0, 0);
    // Depth along the vertical for horizontal members, along x for upright ones.
    const Vec3 ref = std::abs(t.z()) > 0.7 ? Vec3(1, 0, 0) : Vec3(0, 0, 1);
    Vec3 u = ref - ref.dot(t) * t;
    u = u.norm() > 1e-9 ? Vec3(u.normalized()) : Vec3(0, 1, 0);
    const Vec3 v = t.cross(u);
    const Vec3 hu = 0.5 * depth[e] * u, hv = 0.5 * width[e] * v;
    const Vec3 corner[4] = {-hu - hv, hu - hv, hu + hv, -hu + hv};
    float* p = bp + 24 * b;
    for (int end = 0; end < 2; ++end) {
      const Vec3& base = end == 0 ? pa : pb;
      const unsigned char* col = end_colors ? nc + 3 * (end == 0 ? na : nbn) : ec + 3 * k;
      for (int c = 0; c < 4; ++c) {
        const Vec3 q = base + corner[c];
        const int idx = 4 * end + c;
        p[3 * idx] = static_cast<float>(q.x());
        p[3 * idx + 1] = static_cast<float>(q.y());
        p[3 * idx + 2] = static_cast<float>(q.z());
        std::copy_n(col, 3, bc + 3 * (8 * b + idx));
      }
    }
    for (int face = 0; face < 6; ++face) {
      off[6 * b + face] = 24 * b + 4 * face;
      for (int j = 0; j < 4; ++j) con[24 * b + 4 * face + j] = 8 * b + kFaces[face][j];
    }
  }
  off[6 * nb] = 24 * nb;
  box_points->Modified();
  box_colors->Modified();
  box_offsets->Modified();
  box_connectivity->Modified();
  box_cells->SetData(box_offsets, box_connectivity);
  boxes->Modified();

  // Spheres only for the nodes with no intact element (loose spheres); the others are inside
  // their members.
  float* r = radii->GetPointer(0);
  for (std::size_t i = 0; i < n; ++i) {
    bool attached = false;
    for (std::int32_t j = adjacency.offset[i]; j < adjacency.offset[i + 1] && !attached; ++j) {
      attached = intact_flag[NodeElementAdjacency::Element(adjacency.entry[j])] != 0;
    }
    r[i] = attached ? 0.0f : static_cast<float>(model.radius[i]);
  }
  radii->Modified();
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
