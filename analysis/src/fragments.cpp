// Fragment masses, centroids and ground contact (see fragments.hpp).
#include "rubble/analysis/fragments.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rubble/engine/scene.hpp"

namespace rubble::analysis {

bool FragmentOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& what) {
    if (error) *error = what;
    return false;
  };
  if (!(std::isfinite(ground_tolerance) && ground_tolerance >= 0)) {
    return fail("fragment ground_tolerance must be finite and >= 0, got " +
                FormatNumber(ground_tolerance));
  }
  if (!(std::isfinite(rest_speed) && rest_speed >= 0)) {
    return fail("fragment rest_speed must be finite and >= 0, got " + FormatNumber(rest_speed));
  }
  return true;
}

double FragmentSet::SingleSphereShare() const {
  if (!(fragment_mass > 0)) return std::numeric_limits<double>::quiet_NaN();
  return single_sphere_mass / fragment_mass;
}

std::vector<double> FragmentSet::NormalisedMasses() const {
  std::vector<double> x;
  x.reserve(fragments.size());
  for (const Fragment& f : fragments) x.push_back(total_mass > 0 ? f.mass / total_mass : 0.0);
  return x;
}

FragmentSet FindFragments(const std::vector<double>& mass, const std::vector<double>& radius,
                          const Components& components, const std::vector<Vec3>& position,
                          const std::vector<Vec3>& velocity, const FragmentOptions& options,
                          const std::vector<char>& excluded) {
  const std::size_t n = mass.size();
  if (radius.size() != n || components.label.size() != n || position.size() != n ||
      velocity.size() != n || (!excluded.empty() && excluded.size() != n)) {
    throw InputError("FindFragments: per-node arrays disagree in size (" + std::to_string(n) +
                     " masses)");
  }
  std::string error;
  if (!options.IsValid(&error)) throw InputError("FindFragments: " + error);

  const std::size_t num_components = static_cast<std::size_t>(components.count);
  std::vector<char> standing(num_components, 0);
  for (int c : components.standing) standing[static_cast<std::size_t>(c)] = 1;

  // One accumulator per component; fragments are the non-standing ones that hold a node.
  struct Accumulator {
    int nodes = 0;
    double mass = 0, mv2 = 0;
    Vec3 mx = Vec3::Zero();
    int lowest = -1;
    double lowest_gap = std::numeric_limits<double>::infinity();
  };
  std::vector<Accumulator> acc(num_components);
  FragmentSet set;
  for (std::size_t i = 0; i < n; ++i) {
    if (!excluded.empty() && excluded[i]) {
      ++set.excluded_node_count;
      continue;
    }
    set.total_mass += mass[i];
    const auto c = static_cast<std::size_t>(components.label[i]);
    if (standing[c]) {
      set.standing_mass += mass[i];
      ++set.standing_node_count;
      continue;
    }
    Accumulator& a = acc[c];
    ++a.nodes;
    a.mass += mass[i];
    a.mx += mass[i] * position[i];
    a.mv2 += mass[i] * velocity[i].squaredNorm();
    const double gap = position[i].z() - radius[i];
    // The first node stands in while no gap is comparable (non-finite positions).
    if (a.lowest < 0 || gap < a.lowest_gap) {
      a.lowest_gap = gap;
      a.lowest = static_cast<int>(i);
    }
  }

  std::vector<int> fragment_of_component(num_components, -1);
  for (std::size_t c = 0; c < num_components; ++c) {
    const Accumulator& a = acc[c];
    if (a.nodes == 0) continue;
    Fragment f;
    f.component = static_cast<int>(c);
    f.node_count = a.nodes;
    f.mass = a.mass;
    f.centroid = a.mass > 0 ? Vec3(a.mx / a.mass) : Vec3(position[a.lowest]);
    f.lowest_node = a.lowest;
    f.lowest_gap = a.lowest_gap;
    f.rms_speed = a.mass > 0 ? std::sqrt(a.mv2 / a.mass) : 0.0;
    f.touches_ground =
        a.lowest_gap <= options.ground_tolerance * radius[static_cast<std::size_t>(a.lowest)];
    f.at_rest = f.rms_speed <= options.rest_speed;
    set.fragment_mass += f.mass;
    if (f.node_count == 1) set.single_sphere_mass += f.mass;
    set.fragments.push_back(f);
  }
  std::stable_sort(set.fragments.begin(), set.fragments.end(),
                   [](const Fragment& a, const Fragment& b) { return a.mass > b.mass; });
  for (std::size_t k = 0; k < set.fragments.size(); ++k) {
    fragment_of_component[static_cast<std::size_t>(set.fragments[k].component)] =
        static_cast<int>(k);
  }
  set.fragment_of_node.assign(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    if (!excluded.empty() && excluded[i]) continue;
    set.fragment_of_node[i] = fragment_of_component[static_cast<std::size_t>(components.label[i])];
  }
  return set;
}

}  // namespace rubble::analysis
