// `rubble info OUT.h5 [--json]`: what a run file holds (schema: docs/hdf5-schema.md).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "rubble/engine/run_file.hpp"

namespace rubble::app {

namespace {

struct InfoArgs {
  std::string file;
  bool json = false;
};

// Root attributes the schema defines; everything else is listed under "other attributes".
const std::set<std::string> kSchemaAttributes{"scene",          "scene_path", "format_version",
                                              "rubble_version", "integrator", "dt",
                                              "dt_estimate",    "status"};

// JSON has no NaN or infinity: non-finite numbers are null. Integral values are written as
// integers ("4", not "4.0"; the counts among the frame parameters are integers), the others in
// their shortest exact form.
nlohmann::ordered_json JsonNumber(double v) {
  if (!std::isfinite(v)) return nullptr;
  constexpr double kExactInteger = 9007199254740992.0;  // 2^53
  if (v == std::trunc(v) && std::fabs(v) < kExactInteger) return static_cast<std::int64_t>(v);
  return v;
}

std::string Text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

struct Summary {
  std::int64_t frames = 0;
  double t_first = 0, t_last = 0;
  std::size_t failed = 0;   // failed by the failure rule (or of unknown cause)
  std::size_t removed = 0;  // deleted by the protocol (the column removal), not failures
  bool has_energies = false;
  Energies last;
  double total_first = 0, total_last = 0;
};

Summary Summarize(const RunReader& reader) {
  Summary s;
  s.frames = reader.NumFrames();
  const std::vector<double> times = reader.Times();
  if (!times.empty()) {
    s.t_first = times.front();
    s.t_last = times.back();
    const std::vector<Energies> energies = reader.ReadEnergies();
    s.has_energies = true;
    s.last = energies.back();
    s.total_first = energies.front().Total();
    s.total_last = s.last.Total();
    Frame frame;
    reader.ReadFrame(s.frames - 1, frame);
    const std::vector<std::int8_t>& cause = frame.failure_cause;  // empty: elastic-law files
    for (std::size_t e = 0; e < frame.failure_time.size(); ++e) {
      if (!(frame.failure_time[e] <= s.t_last)) continue;
      const bool removed =
          e < cause.size() && cause[e] == static_cast<std::int8_t>(FailureCause::kRemoved);
      ++(removed ? s.removed : s.failed);
    }
  }
  return s;
}

std::vector<std::pair<const char*, double>> EnergyRows(const Energies& e) {
  std::vector<std::pair<const char*, double>> rows;
  for (const EnergyField& f : kEnergyFields) rows.emplace_back(f.name, e.*f.member);
  rows.emplace_back("total", e.Total());
  return rows;
}

std::vector<std::pair<const char*, double>> FrameRows(const FrameParams& f) {
  return {{"cells_x", f.cells_x},
          {"cells_y", f.cells_y},
          {"storeys", f.storeys},
          {"L", f.L},
          {"H", f.H},
          {"alpha", f.alpha},
          {"beta", f.beta},
          {"lambda_c", f.lambda_c},
          {"lambda_b", f.lambda_b},
          {"lambda_s", f.lambda_s},
          {"delta_c", f.delta_c},
          {"delta_b", f.delta_b},
          {"rho_c", f.rho_c},
          {"rho_b", f.rho_b},
          {"rho_s", f.rho_s},
          {"dead_load", f.dead_load},
          {"live_load", f.live_load},
          {"n_column", f.n_column},
          {"n_beam", f.n_beam},
          {"concrete_E", f.concrete.E}};
}

// Drift of the conserved total relative to frame 0; NaN when frame 0's total is 0.
double RelativeDrift(const Summary& s) {
  const double drift = s.total_last - s.total_first;
  return s.total_first != 0 ? drift / std::fabs(s.total_first) : std::nan("");
}

void PrintJson(const RunReader& reader, const Summary& s) {
  using Json = nlohmann::ordered_json;
  const RunStatic& run = reader.Static();
  Json o = {
      {"file", reader.path()},
      {"format_version", JsonNumber(reader.NumberAttribute("format_version").value_or(NAN))},
      {"rubble_version", reader.StringAttribute("rubble_version").value_or("")},
      {"scene_path", run.scene_path},
      {"integrator", run.integrator},
      {"dt", JsonNumber(run.dt)},
      {"dt_estimate", JsonNumber(run.dt_estimate)},
      {"status", reader.StatusText()},
      {"nodes", run.NumNodes()},
      {"elements", run.NumElements()},
      {"frames", s.frames},
      {"t_first", s.frames > 0 ? JsonNumber(s.t_first) : Json(nullptr)},
      {"t_last", s.frames > 0 ? JsonNumber(s.t_last) : Json(nullptr)},
      {"failed_elements", s.failed},
      {"removed_elements", s.removed},
  };
  if (s.has_energies) {
    Json e = Json::object();
    for (const auto& [name, value] : EnergyRows(s.last)) e[name] = JsonNumber(value);
    o["energies"] = e;
    o["energy_drift"] = JsonNumber(s.total_last - s.total_first);
    o["energy_drift_relative"] = JsonNumber(RelativeDrift(s));
  } else {
    o["energies"] = nullptr;
    o["energy_drift"] = nullptr;
    o["energy_drift_relative"] = nullptr;
  }
  if (run.has_frame) {
    Json f = Json::object();
    for (const auto& [name, value] : FrameRows(run.frame)) f[name] = JsonNumber(value);
    f["concrete_name"] = run.frame.concrete.name;
    o["frame"] = f;
  } else {
    o["frame"] = nullptr;
  }
  Json a = Json::object();
  for (const RunAttribute& attr : reader.Attributes()) {
    if (kSchemaAttributes.count(attr.name) != 0) continue;
    a[attr.name] = attr.is_string ? Json(attr.text) : JsonNumber(attr.number);
  }
  o["attributes"] = a;
  // Invalid UTF-8 (a path, an attribute) is replaced, not a reason to lose the output.
  std::printf("%s\n", o.dump(2, ' ', false, Json::error_handler_t::replace).c_str());
}

void PrintText(const RunReader& reader, const Summary& s) {
  const RunStatic& run = reader.Static();
  auto row = [](const char* key, const std::string& value) {
    std::printf("%-18s %s\n", key, value.c_str());
  };
  row("file", reader.path());
  row("format version", Text(reader.NumberAttribute("format_version").value_or(NAN)));
  row("rubble version", reader.StringAttribute("rubble_version").value_or(""));
  row("scene", run.scene_path.empty() ? "(none)" : run.scene_path);
  row("integrator", run.integrator);
  row("dt", Text(run.dt) + " s (stability estimate " + Text(run.dt_estimate) + " s)");
  row("status", reader.StatusText());
  row("nodes", std::to_string(run.NumNodes()));
  row("elements", std::to_string(run.NumElements()));
  row("frames", std::to_string(s.frames));
  if (s.frames == 0) {
    row("time", "(no frames)");
  } else {
    row("time", Text(s.t_first) + " .. " + Text(s.t_last) + " s");
    row("failed elements",
        std::to_string(s.failed) + " of " + std::to_string(run.NumElements()) +
            " by t = " + Text(s.t_last) + " s" +
            (s.removed > 0 ? " (and " + std::to_string(s.removed) + " removed by the protocol)"
                           : ""));
    std::printf("energies at t = %s s [J]\n", Text(s.t_last).c_str());
    for (const auto& [name, value] : EnergyRows(s.last)) {
      std::printf("  %-20s % .9g\n", name, value);
    }
    const double rel = RelativeDrift(s);
    std::printf("  %-20s % .3g J (%s relative to frame 0)\n", "drift of total",
                s.total_last - s.total_first, std::isnan(rel) ? "n/a" : Text(rel).c_str());
  }
  if (run.has_frame) {
    std::printf("frame generator\n");
    for (const auto& [name, value] : FrameRows(run.frame)) {
      std::printf("  %-20s %s\n", name, Text(value).c_str());
    }
    std::printf("  %-20s %s\n", "concrete_name", run.frame.concrete.name.c_str());
  }
  bool header = false;
  for (const RunAttribute& attr : reader.Attributes()) {
    if (kSchemaAttributes.count(attr.name) != 0) continue;
    if (!header) std::printf("other attributes\n");
    header = true;
    std::printf("  %-20s %s\n", attr.name.c_str(),
                attr.is_string ? attr.text.c_str() : Text(attr.number).c_str());
  }
}

}  // namespace

void AddInfoCommand(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<InfoArgs>();
  CLI::App* cmd = app.add_subcommand(
      "info", "Describe a run file: sizes, time range, status, energies, parameters");
  cmd->add_option("file", args->file, "run file written by `rubble run` (HDF5)")->required();
  cmd->add_flag("--json", args->json, "print one JSON object instead of text");
  cmd->callback([args, &exit_code] {
    try {
      const RunReader reader(args->file);
      const Summary summary = Summarize(reader);
      if (args->json) {
        PrintJson(reader, summary);
      } else {
        PrintText(reader, summary);
      }
      exit_code = 0;
    } catch (const InputError& e) {
      std::fprintf(stderr, "rubble: error: %s\n", e.what());
      exit_code = 2;
    }
  });
}

}  // namespace rubble::app
