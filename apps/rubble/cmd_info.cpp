// `rubble info OUT.h5 [--json]`: what a run file holds (schema: docs/hdf5-schema.md).
#include <cmath>
#include <cstdio>
#include <memory>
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

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(c));
      out += buf;
    } else {
      out += c;
    }
  }
  return out;
}

std::string Quote(const std::string& s) { return "\"" + Escape(s) + "\""; }

// Exact in JSON (shortest round trip is not needed: 17 digits read back exactly).
std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string Text(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// A JSON object written member by member, one per line.
class JsonObject {
 public:
  explicit JsonObject(int indent) : indent_(indent) {}
  void Add(const std::string& key, const std::string& raw_value) {
    text_ += (text_.empty() ? "{\n" : ",\n") + std::string(indent_ + 2, ' ') + Quote(key) + ": " +
             raw_value;
  }
  std::string Str() const {
    return text_.empty() ? "{}" : text_ + "\n" + std::string(indent_, ' ') + "}";
  }

 private:
  int indent_;
  std::string text_;
};

struct Summary {
  std::int64_t frames = 0;
  double t_first = 0, t_last = 0;
  std::size_t failed = 0;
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
    for (double t : frame.failure_time) s.failed += t <= s.t_last ? 1 : 0;
  }
  return s;
}

std::vector<std::pair<const char*, double>> EnergyRows(const Energies& e) {
  return {{"kinetic", e.kinetic},
          {"elastic", e.elastic},
          {"gravitational", e.gravitational},
          {"external", e.external},
          {"damping", e.damping},
          {"plastic", e.plastic},
          {"contact_elastic", e.contact_elastic},
          {"contact_dissipated", e.contact_dissipated},
          {"removed", e.removed},
          {"total", e.Total()}};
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
  const RunStatic& run = reader.Static();
  JsonObject o(0);
  o.Add("file", Quote(reader.path()));
  o.Add("format_version", JsonNumber(reader.NumberAttribute("format_version").value_or(NAN)));
  o.Add("rubble_version", Quote(reader.StringAttribute("rubble_version").value_or("")));
  o.Add("scene_path", Quote(run.scene_path));
  o.Add("integrator", Quote(run.integrator));
  o.Add("dt", JsonNumber(run.dt));
  o.Add("dt_estimate", JsonNumber(run.dt_estimate));
  o.Add("status", Quote(reader.Status()));
  o.Add("nodes", std::to_string(run.NumNodes()));
  o.Add("elements", std::to_string(run.NumElements()));
  o.Add("frames", std::to_string(s.frames));
  o.Add("t_first", s.frames > 0 ? JsonNumber(s.t_first) : "null");
  o.Add("t_last", s.frames > 0 ? JsonNumber(s.t_last) : "null");
  o.Add("failed_elements", std::to_string(s.failed));
  if (s.has_energies) {
    JsonObject e(2);
    for (const auto& [name, value] : EnergyRows(s.last)) e.Add(name, JsonNumber(value));
    o.Add("energies", e.Str());
    o.Add("energy_drift", JsonNumber(s.total_last - s.total_first));
    o.Add("energy_drift_relative", JsonNumber(RelativeDrift(s)));
  } else {
    o.Add("energies", "null");
    o.Add("energy_drift", "null");
    o.Add("energy_drift_relative", "null");
  }
  if (run.has_frame) {
    JsonObject f(2);
    for (const auto& [name, value] : FrameRows(run.frame)) f.Add(name, JsonNumber(value));
    f.Add("concrete_name", Quote(run.frame.concrete.name));
    o.Add("frame", f.Str());
  } else {
    o.Add("frame", "null");
  }
  JsonObject a(2);
  for (const RunAttribute& attr : reader.Attributes()) {
    if (kSchemaAttributes.count(attr.name) != 0) continue;
    a.Add(attr.name, attr.is_string ? Quote(attr.text) : JsonNumber(attr.number));
  }
  o.Add("attributes", a.Str());
  std::printf("%s\n", o.Str().c_str());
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
  row("status", reader.Status());
  row("nodes", std::to_string(run.NumNodes()));
  row("elements", std::to_string(run.NumElements()));
  row("frames", std::to_string(s.frames));
  if (s.frames == 0) {
    row("time", "(no frames)");
  } else {
    row("time", Text(s.t_first) + " .. " + Text(s.t_last) + " s");
    row("failed elements", std::to_string(s.failed) + " of " + std::to_string(run.NumElements()) +
                               " by t = " + Text(s.t_last) + " s");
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
