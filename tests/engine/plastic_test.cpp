// The plastic law and failure rule against hand-computed values (paper, Table "tabY-th-damp"),
// the energy budget of a plastic run, and a portal frame losing its middle column.
#include "rubble/engine/plastic.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "rubble/engine/math.hpp"
#include "rubble/engine/model.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "test_scenes.hpp"

namespace rubble {
namespace {

constexpr double kLawTol = 1e-9;     // relative, algebra of the return mapping
constexpr double kBudgetTol = 2e-3;  // energy budget error / work of the loads

// A 0.3 x 0.3 column-like element, 0.3 m long, with the paper's concrete and steel.
struct Element {
  Material mat = test::TestMaterial();
  Section sec = test::SquareSection(0.3);
  BeamParams b;
  PlasticParams p;
  double ei = 0;
  explicit Element(double beta, double t_s = 3.0 / 8.0, double rho = 0.0178) {
    sec.rho_s = rho;
    sec.t_s = t_s;
    b.L0 = 0.3;
    b.EA = mat.E * sec.A;
    b.EIy = b.EIz = ei = mat.E * sec.Iy;
    b.GJ = mat.G * sec.J;
    p.enabled = true;
    p.eps_y = rho * sec.A * mat.f_y / b.EA;
    p.eps_yc = sec.A * mat.f_c / b.EA;
    for (int a = 0; a < 2; ++a) {
      p.phi_y[a] = ByieldMoment() * b.L0 / ei;
      p.comp_coef[a] = t_s * rho * sec.A * sec.h * mat.E_s * b.L0 / ei;
    }
    p.beta = beta;
    p.eps_th = mat.eps_us;
    p.eps_thc = mat.eps_uc;
    p.phi_th = 2 * mat.eps_us * b.L0 / sec.h;
  }
  double ByieldMoment() const { return sec.t_s * sec.rho_s * sec.A * mat.f_y * sec.h; }
  // Moment at end 0 about y after the return mapping, Eq. (M-fi).
  double Moment0(const PlasticUpdate& u) const {
    return ei / b.L0 * (4 * u.theta0_el.y() + 2 * u.theta1_el.y());
  }
};

TEST(PlasticLaw, AxialYieldAtNyInTensionAndNycInCompression) {
  Element el(0.5);
  PlasticState h;
  const double ny = el.sec.rho_s * el.sec.A * el.mat.f_y;  // N^y = rho_s A f_y
  const double nyc = el.sec.A * el.mat.f_c;                // N^y_c = A f_c
  double eps = 0;
  for (int k = 0; k < 400; ++k) {  // tension ramp to 4 eps_y
    eps += 0.01 * el.p.eps_y;
    const PlasticUpdate u = PlasticReturn(el.b, el.p, h, eps, Vec3::Zero(), Vec3::Zero(), true);
    const double n = el.b.EA * u.strain_el;
    if (eps <= el.p.eps_y) {
      EXPECT_NEAR(n, el.b.EA * eps, kLawTol * ny);
    } else {
      EXPECT_NEAR(n, ny, kLawTol * ny);
    }
  }
  EXPECT_NEAR(h.eps_pl, eps - el.p.eps_y, kLawTol * eps);
  // Unloading is elastic with the initial stiffness, down to compressive yield.
  const double eps_pl = h.eps_pl;
  for (int k = 0; k < 2000; ++k) {
    eps -= 0.01 * el.p.eps_y;
    const PlasticUpdate u = PlasticReturn(el.b, el.p, h, eps, Vec3::Zero(), Vec3::Zero(), true);
    const double n = el.b.EA * u.strain_el;
    if (eps - eps_pl >= -el.p.eps_yc) {
      EXPECT_NEAR(n, el.b.EA * (eps - eps_pl), kLawTol * nyc);
    } else {
      EXPECT_NEAR(n, -nyc, kLawTol * nyc);
    }
  }
}

// Cantilever element clamped at end 0 with a tip moment path: the root moment plateaus at
// B^y = t_s rho_s A f_y h while the plastic rotation accumulates; unloading is elastic with
// the initial stiffness.
TEST(PlasticLaw, BendingPlateauAtByAndElasticUnloading) {
  Element el(0.5);
  PlasticState h;
  const double by = el.ByieldMoment();
  // theta0 = 0 (clamped end), theta1 = phi: f0 = 2 phi, f1 = 4 phi: end 1 yields first.
  double phi = 0, m_end1 = 0;
  const double phi_y1 = el.p.phi_y[0] / 4;
  for (int k = 1; k <= 300; ++k) {
    phi = 0.01 * k * phi_y1;
    const PlasticUpdate u = PlasticReturn(el.b, el.p, h, 0.0, Vec3::Zero(), Vec3(0, phi, 0), true);
    m_end1 = el.ei / el.b.L0 * (2 * u.theta0_el.y() + 4 * u.theta1_el.y());
    if (phi <= phi_y1) {
      EXPECT_NEAR(m_end1, el.ei / el.b.L0 * 4 * phi, kLawTol * by);
    }
  }
  EXPECT_NEAR(m_end1, by, kLawTol * by);               // plateau
  EXPECT_NEAR(h.rot_pl[2], phi - phi_y1, 1e-9 * phi);  // accumulated at end 1
  EXPECT_EQ(h.rot_pl[0], 0.0);                         // end 0 still elastic
  // Unload by d phi: the moment drops with the initial stiffness 4 EI / L.
  const double dphi = 0.3 * phi_y1;
  const PlasticUpdate u =
      PlasticReturn(el.b, el.p, h, 0.0, Vec3::Zero(), Vec3(0, phi - dphi, 0), true);
  const double m = el.ei / el.b.L0 * (2 * u.theta0_el.y() + 4 * u.theta1_el.y());
  EXPECT_NEAR(by - m, 4 * el.ei / el.b.L0 * dphi, kLawTol * by);
  EXPECT_NEAR(h.rot_pl[2], phi - phi_y1, 1e-9 * phi);  // unchanged while unloading
}

TEST(PlasticLaw, BothEndsYieldSolveTheTwoByTwoSystem) {
  Element el(0.5);
  PlasticState h;
  // Antisymmetric bending (theta0 = theta1 = phi): both ends yield together at 6 phi = phi_y.
  const double phi = 3 * el.p.phi_y[0] / 6;
  const PlasticUpdate u = PlasticReturn(el.b, el.p, h, 0.0, Vec3(0, phi, 0), Vec3(0, phi, 0), true);
  const double by = el.ByieldMoment();
  EXPECT_NEAR(el.Moment0(u), by, kLawTol * by);
  EXPECT_NEAR(el.ei / el.b.L0 * (2 * u.theta0_el.y() + 4 * u.theta1_el.y()), by, kLawTol * by);
  EXPECT_NEAR(h.rot_pl[0], phi - el.p.phi_y[0] / 6, 1e-9 * phi);
  EXPECT_NEAR(h.rot_pl[2], phi - el.p.phi_y[0] / 6, 1e-9 * phi);
}

// Eq. (DMy): under compression N < 0 the yield moment grows by
// Delta M^y = |N| / (A E_c) * t_s rho_s A h E_s.
TEST(PlasticLaw, CompressionRaisesYieldMomentAsEqDMy) {
  Element el(0.5);
  PlasticState h;
  const double eps = -0.5 * el.p.eps_yc;  // elastic compression
  const double n = el.b.EA * eps;
  const double dmy =
      -n / (el.sec.A * el.mat.E) * el.sec.t_s * el.sec.rho_s * el.sec.A * el.sec.h * el.mat.E_s;
  const double phi = 3 * el.p.phi_y[0];  // far past yield, antisymmetric
  const PlasticUpdate u = PlasticReturn(el.b, el.p, h, eps, Vec3(0, phi, 0), Vec3(0, phi, 0), true);
  const double by = el.ByieldMoment();
  EXPECT_NEAR(el.Moment0(u), by + dmy, kLawTol * by);
  EXPECT_GT(dmy, 0.1 * by);  // the bonus is significant for this column section
}

TEST(PlasticLaw, PsiLowersTheYieldMomentOfTheReversedSign) {
  Element el(0.5, 0.5, 0.0058);
  el.p.psi = 0.25;
  PlasticState h;
  h.service_sign[0] = h.service_sign[1] = +1;  // service moment positive at both ends
  const double phi = 3 * el.p.phi_y[0];
  const PlasticUpdate pos =
      PlasticReturn(el.b, el.p, h, 0, Vec3(0, phi, 0), Vec3(0, phi, 0), false);
  const PlasticUpdate neg =
      PlasticReturn(el.b, el.p, h, 0, Vec3(0, -phi, 0), Vec3(0, -phi, 0), false);
  const double by = el.ByieldMoment();
  EXPECT_NEAR(el.Moment0(pos), by, kLawTol * by);
  EXPECT_NEAR(el.Moment0(neg), -0.25 * by, kLawTol * by);
}

// beta = 0 (Eq. Tbreak_b0): eps / eps^y + max |phi_eff| / phi^{eff,y} >= 1.
TEST(FailureRule, BetaZeroInteractionThreshold) {
  Element el(0.0);
  PlasticState h;
  FailureCause cause;
  const double eps = 0.5 * el.p.eps_y;
  const double a = 0.5 * el.p.phi_y[0] / 4;  // tip rotation giving f1 = 0.5 phi_y
  EXPECT_NEAR(FailureIndex(el.p, h, eps, Vec3::Zero(), Vec3(0, a, 0), &cause), 1.0, kLawTol);
  EXPECT_LT(FailureIndex(el.p, h, 0.99 * eps, Vec3::Zero(), Vec3(0, 0.99 * a, 0), &cause), 1.0);
  EXPECT_GT(FailureIndex(el.p, h, 1.01 * eps, Vec3::Zero(), Vec3(0, a, 0), &cause), 1.0);
  // Compression (Eq. Cbreak_b0) with the compressive threshold; pure axial cause.
  EXPECT_NEAR(FailureIndex(el.p, h, -el.p.eps_yc, Vec3::Zero(), Vec3::Zero(), &cause), 1.0,
              kLawTol);
  EXPECT_EQ(cause, FailureCause::kCompression);
}

// beta = 0.5 (Eq. Tbreak): fails when eps_pl = beta (eps_th - eps_y) in pure tension, i.e. at
// the total strain eps_y + 0.5 (0.05 - eps_y); in pure bending when |phi_pl| = beta phi_th.
TEST(FailureRule, BetaHalfPlasticThresholds) {
  Element el(0.5);
  PlasticState h;
  FailureCause cause;
  const double eps_fail = el.p.eps_y + 0.5 * (0.05 - el.p.eps_y);
  PlasticReturn(el.b, el.p, h, 0.999 * eps_fail, Vec3::Zero(), Vec3::Zero(), true);
  EXPECT_LT(FailureIndex(el.p, h, el.p.eps_y, Vec3::Zero(), Vec3::Zero(), &cause), 1.0);
  PlasticReturn(el.b, el.p, h, 1.001 * eps_fail, Vec3::Zero(), Vec3::Zero(), true);
  EXPECT_GT(FailureIndex(el.p, h, el.p.eps_y, Vec3::Zero(), Vec3::Zero(), &cause), 1.0);
  EXPECT_EQ(cause, FailureCause::kTension);
  // Rotation: phi_th = 2 eps_us L / h = 0.1 rad here (h = L); beta phi_th = 0.05 rad.
  EXPECT_NEAR(el.p.phi_th, 0.1, 1e-12);
  PlasticState r;
  r.rot_pl[2] = 0.0499;
  EXPECT_LT(FailureIndex(el.p, r, 0, Vec3::Zero(), Vec3::Zero(), &cause), 1.0);
  r.rot_pl[2] = 0.0501;
  EXPECT_GT(FailureIndex(el.p, r, 0, Vec3::Zero(), Vec3::Zero(), &cause), 1.0);
  EXPECT_EQ(cause, FailureCause::kRotation);
}

// plasticity.failure_rotation = "resultant": per end, the root-sum-square of the two bending
// axes' utilisations instead of the max over ends and axes. Utilisations 0.8 (y) and 0.7 (z)
// at one end: the max rule gives 0.8 (holds), the resultant hypot(0.8, 0.7) = 1.063 (fails);
// one axis alone gives the same index under both readings, at beta = 0 and beta > 0.
TEST(FailureRule, ResultantRotationCombinesTheBendingAxesPerEnd) {
  for (const double beta : {0.0, 0.5}) {
    Element el(beta);
    PlasticState h;
    Vec3 th0 = Vec3::Zero(), th1 = Vec3::Zero();
    if (beta == 0.0) {
      // f1 = 4 theta1 (theta0 = 0) per axis: theta1 = u phi_y / 4.
      th1 = Vec3(0, 0.8 * el.p.phi_y[0] / 4, 0.7 * el.p.phi_y[1] / 4);
    } else {
      h.rot_pl[2] = 0.8 * beta * el.p.phi_th;   // end 1, y
      h.rot_pl[3] = -0.7 * beta * el.p.phi_th;  // end 1, z (the sign does not matter)
      h.rot_pl[0] = 0.75 * beta * el.p.phi_th;  // end 0, y: the ends are not combined
    }
    FailureCause cause;
    EXPECT_NEAR(FailureIndex(el.p, h, 0, th0, th1, &cause), 0.8, kLawTol) << beta;
    el.p.rotation_resultant = true;
    EXPECT_NEAR(FailureIndex(el.p, h, 0, th0, th1, &cause), std::hypot(0.8, 0.7), kLawTol) << beta;
    EXPECT_EQ(cause, FailureCause::kRotation);
    // One axis alone: the same under both readings.
    if (beta == 0.0) {
      th1.z() = 0;
    } else {
      h.rot_pl[3] = 0;
    }
    const double resultant = FailureIndex(el.p, h, 0, th0, th1, &cause);
    el.p.rotation_resultant = false;
    EXPECT_EQ(resultant, FailureIndex(el.p, h, 0, th0, th1, &cause)) << beta;
  }
}

// ---------------------------------------------------------------- whole engine

Scene PlasticCantilever(double load_factor, double beta) {
  Scene sc = test::LineScene(8, 2.0, 0.2);
  sc.simulation.global_damping = 40;
  sc.plasticity.enabled = true;
  sc.plasticity.beta = beta;
  Section& s = sc.sections[0];
  s.rho_s = 0.0178;
  s.t_s = 3.0 / 8.0;
  sc.materials[0] = Material{};  // paper's concrete with damping
  sc.materials[0].name = "concrete";
  const double by = s.t_s * s.rho_s * s.A * 440e6 * s.h;
  sc.loads.push_back(LoadRecord{8, Vec3(0, 0, -load_factor * by / 2.0), Vec3::Zero()});
  return sc;
}

// plasticity.rotation_threshold: "table" (the default) gives every element the paper's table
// value 2 eps_u,s = 0.1 rad, "exact" gives each element phi_th = 2 eps_u,s L^e / h^e (a slab
// element of the paper's mesh, L^e / h^e = h_b / h_s = 5, gets 0.5 rad; beams and columns ~0.1).
TEST(FailureRule, RotationThresholdReadings) {
  const std::string frame =
      "[simulation]\nt_end = 0.01\n[frame]\ncells = [1, 1, 1]\nalpha = 1.0\nbeta = 0.2\n";
  for (const char* reading :
       {"", "rotation_threshold = \"exact\"\n", "rotation_threshold = \"table\"\n"}) {
    const Scene scene = ParseScene(frame + "[plasticity]\n" + reading, "p.toml");
    const bool table = std::string(reading).find("exact") == std::string::npos;  // default
    const Model model(scene);
    const double eps_us = scene.materials[0].eps_us;
    int slabs = 0;
    for (std::size_t e = 0; e < scene.elements.size(); ++e) {
      const ElementRecord& r = scene.elements[e];
      const Section& sec = scene.sections[r.section];
      const double l0 = (scene.nodes[r.n1].x - scene.nodes[r.n0].x).norm();
      const double expected = table ? 2 * eps_us : 2 * eps_us * l0 / sec.h;
      ASSERT_NEAR(model.element_plastic_params(e).phi_th, expected, 1e-12 * expected)
          << reading << " element " << e;
      if (r.kind == MemberKind::kSlab) {
        ++slabs;
        EXPECT_NEAR(model.element_plastic_params(e).phi_th, table ? 0.1 : 0.5, 1e-9) << reading;
      }
    }
    EXPECT_GT(slabs, 0);
  }
}

// Below the plastic collapse load P_y = B^y / L the cantilever settles elastically; above it
// the root hinge keeps rotating (plastic rotation grows) and the budget still closes.
TEST(PlasticCantilever, HingeFormsAboveCollapseLoadAndBudgetCloses) {
  {
    // Suddenly applied: the dynamic peak is up to twice the static moment.
    Simulation sim(PlasticCantilever(0.45, 0.5), 1);
    sim.Advance(std::llround(0.2 / sim.dt()));
    EXPECT_EQ(sim.model().NumPlasticised(), 0u);
  }
  Simulation sim(PlasticCantilever(1.3, 0.5), 1);
  const double e0 = sim.model().ComputeEnergies().Total();
  sim.Advance(std::llround(0.05 / sim.dt()));
  const double w1 = -sim.model().nodes().x[8].z();
  sim.Advance(std::llround(0.05 / sim.dt()));
  const double w2 = -sim.model().nodes().x[8].z();
  EXPECT_GT(sim.model().NumPlasticised(), 0u);
  EXPECT_GT(w2, w1 * 1.2);  // keeps going: a mechanism
  const Energies e = sim.model().ComputeEnergies();
  EXPECT_GT(e.plastic, 0.0);
  EXPECT_LT(std::abs(e.Total() - e0), kBudgetTol * std::abs(e.external))
      << "plastic " << e.plastic << " external " << e.external;
}

// Two-bay portal frame (three columns, two beams) whose middle column is removed: with strong
// beams it stands; with weak ones the first failures are at beam ends next to the joints
// (the lost column's joint or the outer columns), by rotation.
struct Portal {
  Scene scene;
  std::vector<int> middle_column;
  std::vector<int> joints;  // node indices of the three beam-column joints
};

Portal MakePortal(double beam_rho) {
  Portal p;
  Scene& sc = p.scene;
  sc.source_path = "<portal>";
  sc.simulation.gravity = Vec3(0, 0, -9.81);
  sc.plasticity.enabled = true;
  sc.plasticity.beta = 0.0;
  Material m;
  m.name = "concrete";
  sc.materials.push_back(m);
  Section col = test::SquareSection(0.4);  // strong columns: the beams decide
  col.name = "column";
  col.rho_s = 0.0178;
  col.t_s = 3.0 / 8.0;
  Section beam = test::SquareSection(0.3);
  beam.name = "beam";
  beam.rho_s = beam_rho;
  beam.t_s = 0.5;
  sc.sections = {col, beam};
  const int nc = 6, nb = 8;
  const double H = 3.0, L = 4.0;
  auto add_node = [&](Vec3 x, Support sup) {
    NodeRecord r;
    r.id = static_cast<std::int64_t>(sc.nodes.size());
    r.x = x;
    r.support = sup;
    r.radius = 0.12;
    r.mass = 2500 * 0.09 * 0.4 + 3000.0 / nb;  // element share + a slab's mass per node
    sc.nodes.push_back(r);
    return static_cast<int>(sc.nodes.size() - 1);
  };
  auto add_element = [&](int a, int b, int section, MemberKind kind) {
    ElementRecord e;
    e.n0 = a;
    e.n1 = b;
    e.section = section;
    e.kind = kind;
    sc.elements.push_back(e);
    return static_cast<int>(sc.elements.size() - 1);
  };
  for (int c = 0; c < 3; ++c) {
    int prev = add_node(Vec3(c * L, 0, 0), Support::kClamped);
    for (int k = 1; k <= nc; ++k) {
      const int node = add_node(Vec3(c * L, 0, H * k / nc), Support::kFree);
      const int e = add_element(prev, node, 0, MemberKind::kColumn);
      if (c == 1) p.middle_column.push_back(e);
      prev = node;
    }
    p.joints.push_back(prev);
  }
  for (int bay = 0; bay < 2; ++bay) {
    int prev = p.joints[bay];
    for (int k = 1; k <= nb; ++k) {
      const int node =
          k == nb ? p.joints[bay + 1] : add_node(Vec3(bay * L + L * k / nb, 0, H), Support::kFree);
      add_element(prev, node, 1, MemberKind::kBeam);
      prev = node;
    }
  }
  sc.simulation.global_damping = 2.0;
  return p;
}

TEST(PortalFrame, StandsWithStrongBeamsAndFailsAtBeamEndsWithWeakOnes) {
  for (const double rho : {0.03, 0.004}) {
    Portal portal = MakePortal(rho);
    Simulation sim(portal.scene, 1);
    // Quasi-static service state first (heavy damping), then remove the middle column.
    sim.model().set_global_damping(60.0);
    sim.Advance(std::llround(0.3 / sim.dt()));
    ASSERT_TRUE(sim.model().failures().empty()) << "rho " << rho;
    sim.model().set_global_damping(2.0);
    for (int e : portal.middle_column) sim.model().RemoveElement(e, sim.time());
    sim.Advance(std::llround(0.4 / sim.dt()));
    std::vector<FailureEvent> failed;
    for (const FailureEvent& f : sim.model().failures())
      if (f.cause != FailureCause::kRemoved) failed.push_back(f);
    const double sag =
        portal.scene.nodes[portal.joints[1]].x.z() - sim.model().nodes().x[portal.joints[1]].z();
    for (const FailureEvent& f : failed) {
      const ElementRecord& er = portal.scene.elements[f.element];
      std::printf("rho %.3f: t %.4f element %d kind %s nodes %d-%d cause %s\n", rho, f.time,
                  f.element, ToString(er.kind), er.n0, er.n1, ToString(f.cause));
      if (&f - failed.data() > 5) break;
    }
    if (rho > 0.01) {
      EXPECT_TRUE(failed.empty()) << failed.size() << " failures with strong beams";
      EXPECT_LT(sag, 0.05) << "strong beams should carry the load";
    } else {
      ASSERT_FALSE(failed.empty()) << "weak beams should fail";
      const FailureEvent& first = failed.front();
      const ElementRecord& er = portal.scene.elements[first.element];
      EXPECT_EQ(er.kind, MemberKind::kBeam);
      const bool at_joint =
          std::find(portal.joints.begin(), portal.joints.end(), er.n0) != portal.joints.end() ||
          std::find(portal.joints.begin(), portal.joints.end(), er.n1) != portal.joints.end();
      EXPECT_TRUE(at_joint) << "first failure at element " << first.element;
      EXPECT_EQ(first.cause, FailureCause::kRotation);
    }
  }
}

}  // namespace
}  // namespace rubble
