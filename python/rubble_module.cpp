// `import rubble`: the engine, run files, analysis and studies for Python (pybind11), one
// translation unit. The pure-Python part of the package (python/rubble/__init__.py) wraps what is
// nicer in Python (overrides as a dict, the analysis report as a dict). Reference: docs/python.md.
//
// Node state is handed out without copies: numpy arrays over the engine's contiguous vectors
// (Vec3 = 3 doubles, Quat = 4 doubles x, y, z, w), whose base is the Simulation object, so the
// simulation lives as long as any view. The vectors are sized once, when the Model is built,
// and never reallocated, so a view stays valid for the simulation's life.
#include <omp.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "rubble/analysis/report.hpp"
#include "rubble/engine/outcomes.hpp"
#include "rubble/engine/run_file.hpp"
#include "rubble/engine/scene.hpp"
#include "rubble/engine/scene_io.hpp"
#include "rubble/engine/simulation.hpp"
#include "rubble/studies/accuracy.hpp"
#include "rubble/studies/sweep.hpp"

namespace py = pybind11;
using namespace pybind11::literals;

namespace rubble::python {
namespace {

static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be 3 packed doubles");
static_assert(sizeof(Quat) == 4 * sizeof(double), "Quat must be 4 packed doubles");

// An (n, 3) array over a vector of Vec3, an (n, 4) one over Quats, an (n,) one over doubles;
// `base` keeps the owner alive. Read-only unless `writable`.
py::array Vec3View(const std::vector<Vec3>& v, py::handle base, bool writable) {
  const auto n = static_cast<py::ssize_t>(v.size());
  py::array a(py::dtype::of<double>(), {n, py::ssize_t{3}},
              {static_cast<py::ssize_t>(sizeof(Vec3)), static_cast<py::ssize_t>(sizeof(double))},
              v.empty() ? nullptr : v.front().data(), base);
  if (!writable) a.attr("setflags")("write"_a = false);
  return a;
}
py::array QuatView(const std::vector<Quat>& q, py::handle base, bool writable) {
  const auto n = static_cast<py::ssize_t>(q.size());
  py::array a(py::dtype::of<double>(), {n, py::ssize_t{4}},
              {static_cast<py::ssize_t>(sizeof(Quat)), static_cast<py::ssize_t>(sizeof(double))},
              q.empty() ? nullptr : q.front().coeffs().data(), base);
  if (!writable) a.attr("setflags")("write"_a = false);
  return a;
}
template <typename T>
py::array VectorView(const std::vector<T>& v, py::handle base, bool writable) {
  py::array a(py::dtype::of<T>(), {static_cast<py::ssize_t>(v.size())}, {}, v.data(), base);
  if (!writable) a.attr("setflags")("write"_a = false);
  return a;
}
// (n, 2) over the connectivity's 2 n indices.
py::array PairView(const std::vector<std::int32_t>& v, py::handle base) {
  py::array a(py::dtype::of<std::int32_t>(),
              {static_cast<py::ssize_t>(v.size() / 2), py::ssize_t{2}}, {}, v.data(), base);
  a.attr("setflags")("write"_a = false);
  return a;
}

// A path argument: str or os.PathLike.
std::string PathArg(const py::object& path) {
  return py::module_::import("os").attr("fspath")(path).cast<std::string>();
}

// Copies an (n, 3) array into a vector of Vec3 of the same n.
void CopyInto(std::vector<Vec3>& dst,
              const py::array_t<double, py::array::c_style | py::array::forcecast>& src,
              const char* what) {
  if (src.ndim() != 2 || src.shape(1) != 3 ||
      static_cast<std::size_t>(src.shape(0)) != dst.size()) {
    throw py::value_error(std::string(what) + ": expected an array of shape (" +
                          std::to_string(dst.size()) + ", 3)");
  }
  const double* p = src.data();
  for (std::size_t i = 0; i < dst.size(); ++i) dst[i] = Vec3(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
}

py::dict EnergiesDict(const Energies& e) {
  py::dict d;
  for (const EnergyField& f : kEnergyFields) d[f.name] = e.*f.member;
  d["total"] = e.Total();
  return d;
}

// The CLI's default thread count (apps/rubble/cmd_run.cpp): one thread for small models, whose
// steps are shorter than the threads' barriers.
int DefaultThreads(const Scene& scene) {
  constexpr std::size_t kNodesPerExtraThread = 1000;
  return scene.nodes.size() < kNodesPerExtraThread ? 1 : omp_get_max_threads();
}

// A Simulation with the scene it was built from (for run files' static part and messages).
struct PySimulation {
  PySimulation(const Scene& s, int threads)
      : scene(s), sim(s, threads > 0 ? threads : DefaultThreads(s)) {}
  Scene scene;
  Simulation sim;
  bool verlet() const { return sim.options().integrator == IntegratorKind::kVerlet; }
};

// Runs to t_end like `rubble run` (RunSimulation), with the protocol; Ctrl-C interrupts.
py::dict Run(PySimulation& self, const py::object& output_arg, std::optional<double> t_end,
             std::optional<double> output_interval, double max_speed) {
  Simulation& sim = self.sim;
  std::optional<std::string> output;
  if (!output_arg.is_none()) output = PathArg(output_arg);
  RunControl control;
  control.t_end = t_end.value_or(sim.options().t_end);
  control.output_interval = output_interval.value_or(sim.options().output_interval);
  control.max_speed = max_speed;
  if (!(control.t_end > 0) || !std::isfinite(control.t_end))
    throw InputError("t_end: value '" + FormatNumber(control.t_end) + "': must be positive");
  if (!(control.output_interval > 0) || !std::isfinite(control.output_interval)) {
    throw InputError("output_interval: value '" + FormatNumber(control.output_interval) +
                     "': must be positive");
  }
  std::atomic<bool> stop{false};
  bool interrupted = false;
  control.stop = &stop;
  control.progress_interval_s = 0.2;
  control.progress = [&](const RunProgress&) {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) {
      interrupted = true;
      stop.store(true);
    }
  };
  std::unique_ptr<RunWriter> writer;
  if (output) {
    RunStatic run;
    sim.FillRunStatic(run);
    writer = std::make_unique<RunWriter>(*output, run);
  }
  RunResult r;
  {
    py::gil_scoped_release release;
    r = RunSimulation(sim, writer.get(), control);
    if (writer) writer->Close(r.status);
  }
  if (interrupted) throw py::error_already_set();
  auto number = [](double v) { return std::isfinite(v) ? py::object(py::float_(v)) : py::none(); };
  py::list removal_times;  // one per removal group
  for (double t : r.removal_times) removal_times.append(number(t));
  return py::dict(
      "status"_a = r.status, "exit_code"_a = r.exit_code, "steps"_a = r.steps,
      "frames"_a = r.frames, "wall_s"_a = r.wall_s, "time"_a = r.time,
      "end_phase"_a = ToString(r.end_phase), "service_status"_a = ToString(r.service_status),
      "equilibrium_converged"_a = r.equilibrium_converged,
      "equilibrium_time"_a = number(r.equilibrium_time), "removal_time"_a = number(r.removal_time),
      "removal_times"_a = removal_times, "failed_elements"_a = r.failed_elements,
      "peak_kinetic_energy"_a = r.peak_kinetic_energy, "output"_a = output);
}

// A run file opened for reading; close() releases the HDF5 file.
struct PyRunFile {
  explicit PyRunFile(const py::object& path) : reader(std::make_unique<RunReader>(PathArg(path))) {}
  std::unique_ptr<RunReader> reader;
  const RunReader& get() const {
    if (!reader) throw py::value_error("the run file is closed");
    return *reader;
  }
  std::int64_t Index(std::int64_t k) const {
    const std::int64_t n = get().NumFrames();
    const std::int64_t i = k < 0 ? k + n : k;
    if (i < 0 || i >= n) {
      throw py::index_error("frame " + std::to_string(k) + " out of range (" + std::to_string(n) +
                            " frames)");
    }
    return i;
  }
};

// Frame k as a dict of numpy arrays over one freshly read Frame (no second copy): the arrays
// share a capsule that frees the Frame with the last of them.
py::dict ReadFrame(const PyRunFile& self, std::int64_t k) {
  const std::int64_t i = self.Index(k);
  auto frame = std::make_unique<Frame>();
  {
    py::gil_scoped_release release;
    self.get().ReadFrame(i, *frame);
  }
  const Frame& f = *frame;
  py::capsule owner(frame.release(), [](void* p) { delete static_cast<Frame*>(p); });
  py::dict d("index"_a = i, "time"_a = f.time, "step"_a = f.step,
             "positions"_a = Vec3View(f.position, owner, false),
             "velocities"_a = Vec3View(f.velocity, owner, false),
             "angular_velocities"_a = Vec3View(f.angular_velocity, owner, false),
             "orientations"_a = QuatView(f.orientation, owner, false),
             "failure_time"_a = VectorView(f.failure_time, owner, false),
             "energies"_a = EnergiesDict(f.energies));
  // As /elements/intact of that frame: failure_time is the final one.
  py::array_t<bool> intact(static_cast<py::ssize_t>(f.failure_time.size()));
  auto in = intact.mutable_unchecked<1>();
  for (std::size_t e = 0; e < f.failure_time.size(); ++e) in(e) = !(f.failure_time[e] <= f.time);
  d["intact"] = intact;
  // The plastic law's data where the file has it (None otherwise): failure_cause (E,) int8,
  // the final one as failure_time (docs/hdf5-schema.md codes), damage and plastic (E,) of
  // this frame.
  if (f.failure_cause.empty()) {
    d["failure_cause"] = py::none();
  } else {
    py::array_t<std::int8_t> cause(static_cast<py::ssize_t>(f.failure_cause.size()));
    std::copy(f.failure_cause.begin(), f.failure_cause.end(), cause.mutable_data());
    d["failure_cause"] = cause;
  }
  d["damage"] = f.damage.empty() ? py::object(py::none()) : VectorView(f.damage, owner, false);
  d["plastic"] = f.plastic.empty() ? py::object(py::none()) : VectorView(f.plastic, owner, false);
  return d;
}

// Python-driven runs: a run file written frame by frame from a Simulation.
struct PyRunWriter {
  PyRunWriter(const py::object& path, PySimulation& sim) {
    RunStatic run;
    sim.sim.FillRunStatic(run);
    RunWriterOptions options;
    options.threads = sim.sim.model().threads();  // the frames' rows packed on them
    writer = std::make_unique<RunWriter>(PathArg(path), run, options);
  }
  std::unique_ptr<RunWriter> writer;
  Frame frame;
  RunWriter& get() {
    if (!writer) throw py::value_error("the run writer is closed");
    return *writer;
  }
};

// `rubble analyze`'s report of a run file as its JSON text (`json`) or its fragment list's
// CSV (`--csv`), with the CLI's options.
std::string AnalyzeText(const std::string& path, std::int64_t frame, bool history,
                        std::optional<double> drop_threshold, std::optional<double> rest_speed,
                        std::optional<double> ground_tolerance, int bins_per_decade, bool json,
                        double debris_cell) {
  analysis::AnalyzeOptions options;
  options.frame = frame;
  options.history = history;
  if (drop_threshold) options.demolition.drop_threshold = *drop_threshold;
  if (rest_speed) options.fragments.rest_speed = *rest_speed;
  if (ground_tolerance) options.fragments.ground_tolerance = *ground_tolerance;
  options.bins_per_decade = bins_per_decade;
  options.debris.cell = debris_cell;
  py::gil_scoped_release release;
  const analysis::AnalysisReport report = analysis::AnalyzeRun(path, options);
  std::ostringstream out;
  if (json) {
    analysis::WriteReportJson(report, out);
  } else {
    analysis::WriteFragmentsCsv(report, out);
  }
  return out.str();
}

// Progress lines to Python's sys.stderr (what the CLI prints to its stderr); nothing when quiet.
// Called with the GIL released (the sweep runs without it).
studies::Progress StderrProgress(bool quiet) {
  if (quiet) return {};
  return [](const std::string& line) {
    py::gil_scoped_acquire gil;
    py::module_::import("sys").attr("stderr").attr("write")(line + "\n");
  };
}

// The studies' stop: a pending signal's Python handler has raised (KeyboardInterrupt on Ctrl-C);
// `interrupted` says so, and the caller rethrows the error once the runs are stopped.
std::function<bool()> SignalStop(bool& interrupted) {
  return [&interrupted] {
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) interrupted = true;
    return interrupted;
  };
}

// `rubble sweep FILE -o DIR`, the sweep run by the studies library with `rubble_exe` as each
// point's `rubble run`, as JSON text: {"rows": [...], "boundaries": [...], "interrupted": b,
// "exit_status": n}. No figures (the renderer needs the CLI's executable: rubble_link_render).
std::string SweepText(const std::string& file, const std::string& dir, int jobs,
                      const std::string& rubble_exe, const std::string& boundary, bool quiet) {
  if (jobs < 0) throw InputError("jobs: value '" + std::to_string(jobs) + "': must be >= 1");
  const studies::SweepSpec spec = studies::LoadSweep(file, boundary);
  studies::SweepOptions options;
  options.dir = dir;
  options.rubble_exe = rubble_exe;
  options.jobs = jobs;
  // No figures: the renderer needs the GLX shim linked into the executable, which python3
  // is not (rubble_link_render), and the module does not load it.
  options.progress = StderrProgress(quiet);
  bool interrupted = false;
  options.stop = SignalStop(interrupted);
  studies::Outcome out;
  {
    py::gil_scoped_release release;
    out = studies::RunSweep(spec, options);
  }
  if (interrupted) throw py::error_already_set();
  studies::Json result;
  result["rows"] = out.rows;
  result["boundaries"] = out.boundaries;
  result["interrupted"] = out.interrupted;
  result["exit_status"] = studies::ExitStatus(out);
  return result.dump();
}

// `rubble study accuracy FILE -o DIR`: the summary, the path of accuracy.csv and the exit
// status, as a dict.
py::dict Study(const std::string& file, const std::string& dir, int jobs, bool quick,
               const std::string& rubble_exe, bool quiet) {
  if (jobs < 0) throw InputError("jobs: value '" + std::to_string(jobs) + "': must be >= 1");
  studies::AccuracyOptions options;
  options.dir = dir;
  options.rubble_exe = rubble_exe;
  options.jobs = jobs;
  options.quick = quick;
  // No charts (as SweepText: options.plots stays empty).
  options.progress = StderrProgress(quiet);
  bool interrupted = false;
  options.stop = SignalStop(interrupted);
  studies::AccuracyResult r;
  {
    py::gil_scoped_release release;
    r = studies::RunAccuracyStudy(file, options);
  }
  if (interrupted) throw py::error_already_set();
  return py::dict("table"_a = r.table, "summary"_a = r.summary, "exit_status"_a = r.exit_status);
}

// The words of an enum (outcomes.hpp's ToString of every value), empty ones left out.
template <typename E, std::size_t N>
py::tuple Words(const std::array<E, N>& values) {
  py::list out;
  for (const E v : values) {
    const std::string w = ToString(v);
    if (!w.empty()) out.append(w);
  }
  return py::tuple(out);
}
// {code: word} of an enum stored as a code in run files (failure_cause, member_kind).
template <typename E, std::size_t N>
py::dict CodeWords(const std::array<E, N>& values) {
  py::dict out;
  for (const E v : values) out[py::int_(static_cast<int>(v))] = ToString(v);
  return out;
}

}  // namespace
}  // namespace rubble::python

PYBIND11_MODULE(_rubble, m) {
  using namespace rubble;
  using namespace rubble::python;
  m.doc() = "rubble: DEM progressive-collapse simulator for RC frames (docs/python.md)";
  m.attr("__version__") = RUBBLE_VERSION;
  m.attr("run_file_format_version") = kRunFileFormatVersion;
  // Bad input (scene, options, run files): the engine's one-line message.
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  static py::exception<WriteError> write_error(m, "WriteError", PyExc_OSError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      input_error(e.what());
    } catch (const WriteError& e) {
      write_error(e.what());
    }
  });

  py::class_<Scene>(m, "Scene", "A scene as read and validated (docs/scene-format.md)")
      .def_property_readonly("num_nodes", [](const Scene& s) { return s.nodes.size(); })
      .def_property_readonly("num_elements", [](const Scene& s) { return s.elements.size(); })
      .def_property_readonly("source_path", [](const Scene& s) { return s.source_path; })
      .def_property_readonly("text", [](const Scene& s) { return s.source_text; })
      .def_property_readonly("has_frame", [](const Scene& s) { return s.frame.has_value(); })
      .def_property_readonly("has_protocol", [](const Scene& s) { return s.protocol.enabled; })
      .def_property(
          "t_end", [](const Scene& s) { return s.simulation.t_end; },
          [](Scene& s, double t) { s.simulation.t_end = t; }, "[s] simulation.t_end")
      .def_property(
          "dt", [](const Scene& s) { return s.simulation.dt; },
          [](Scene& s, std::optional<double> dt) { s.simulation.dt = dt; },
          "[s] simulation.dt; None: from the stability estimate")
      .def_property(
          "integrator",
          [](const Scene& s) { return std::string(ToString(s.simulation.integrator)); },
          [](Scene& s, const std::string& name) {
            const auto k = ParseIntegratorKind(name);
            if (!k) throw InputError("integrator: value '" + name + "': not gear5 or verlet");
            s.simulation.integrator = *k;
          },
          "\"gear5\" or \"verlet\"")
      .def_property(
          "output_interval", [](const Scene& s) { return s.simulation.output_interval; },
          [](Scene& s, double t) { s.simulation.output_interval = t; },
          "[s] between frames of a run file")
      .def("__repr__", [](const Scene& s) {
        return "<rubble.Scene '" + s.source_path + "': " + std::to_string(s.nodes.size()) +
               " nodes, " + std::to_string(s.elements.size()) + " elements>";
      });

  m.def(
      "_load_scene",
      [](const std::string& path, const std::vector<std::string>& overrides) {
        return LoadScene(path, overrides, "overrides");
      },
      "path"_a, "overrides"_a = std::vector<std::string>{});
  m.def(
      "_parse_scene",
      [](const std::string& text, const std::string& name,
         const std::vector<std::string>& overrides) {
        if (overrides.empty()) return ParseScene(text, name);
        return ParseScene(ApplySceneOverrides(text, name, overrides, "overrides"), name);
      },
      "text"_a, "name"_a, "overrides"_a = std::vector<std::string>{});

  py::class_<PySimulation>(m, "Simulation", "A model, its integrator and the clock")
      .def(py::init<const Scene&, int>(), "scene"_a, "threads"_a = 0,
           "threads = 0: one for models under 1000 nodes, else OpenMP's default (as rubble run)")
      .def(
          "advance",
          [](PySimulation& s, std::int64_t n) {
            if (n < 0) throw py::value_error("advance: n must be >= 0");
            py::gil_scoped_release release;
            s.sim.Advance(n);
          },
          "n"_a = 1, "Advances n steps of dt (no protocol, no output)")
      .def("run", &Run, "output"_a = py::none(), "t_end"_a = py::none(),
           "output_interval"_a = py::none(), "max_speed"_a = 1000.0,
           "What `rubble run` does: t_end / dt steps from now with the scene's [protocol], "
           "writing a run file to `output` when given; returns the run's summary")
      .def_property_readonly("time", [](const PySimulation& s) { return s.sim.time(); })
      .def_property_readonly("steps", [](const PySimulation& s) { return s.sim.steps(); })
      .def_property_readonly("dt", [](const PySimulation& s) { return s.sim.dt(); })
      .def_property_readonly("dt_estimate",
                             [](const PySimulation& s) { return s.sim.dt_estimate(); })
      .def_property_readonly("integrator",
                             [](PySimulation& s) { return std::string(s.sim.integrator().Name()); })
      .def_property_readonly("threads",
                             [](const PySimulation& s) { return s.sim.model().threads(); })
      .def_property_readonly("num_nodes",
                             [](const PySimulation& s) { return s.sim.model().NumNodes(); })
      .def_property_readonly("num_elements",
                             [](const PySimulation& s) { return s.sim.model().NumElements(); })
      .def_property_readonly("scene", [](const PySimulation& s) { return s.scene; })
      .def_property(
          "global_damping", [](const PySimulation& s) { return s.sim.model().global_damping(); },
          [](PySimulation& s, double c) {
            if (!(c >= 0) || !std::isfinite(c))
              throw py::value_error("global_damping must be >= 0");
            s.sim.model().set_global_damping(c);
          },
          "[1/s] mass-proportional damping now in force")
      // Views (no copies). Velocities are writable under verlet, which reads them at every
      // step; gear5 keeps them in its history (the writes would be lost): set_velocities().
      .def_property_readonly(
          "positions",
          [](py::object self) {
            return Vec3View(self.cast<PySimulation&>().sim.model().nodes().x, self, false);
          },
          "(N, 3) [m], read-only view; set_positions() to change")
      .def_property_readonly(
          "velocities",
          [](py::object self) {
            auto& s = self.cast<PySimulation&>();
            return Vec3View(s.sim.model().nodes().v, self, s.verlet());
          },
          "(N, 3) [m/s] view, writable under verlet; set_velocities() for either integrator")
      .def_property_readonly(
          "angular_velocities",
          [](py::object self) {
            auto& s = self.cast<PySimulation&>();
            return Vec3View(s.sim.model().nodes().w, self, s.verlet());
          },
          "(N, 3) [rad/s] world frame, view, writable under verlet")
      .def_property_readonly(
          "orientations",
          [](py::object self) {
            return QuatView(self.cast<PySimulation&>().sim.model().nodes().q, self, false);
          },
          "(N, 4) unit quaternions (x, y, z, w), body -> world, read-only view")
      .def_property_readonly(
          "masses",
          [](py::object self) {
            return VectorView(self.cast<PySimulation&>().sim.model().nodes().mass, self, false);
          },
          "(N,) [kg] read-only view")
      .def_property_readonly(
          "radii",
          [](py::object self) {
            return VectorView(self.cast<PySimulation&>().sim.model().nodes().radius, self, false);
          },
          "(N,) [m] read-only view")
      .def_property_readonly(
          "inertias",
          [](py::object self) {
            return VectorView(self.cast<PySimulation&>().sim.model().nodes().inertia, self, false);
          },
          "(N,) [kg m^2] read-only view")
      .def_property_readonly(
          "failure_time",
          [](py::object self) {
            return VectorView(self.cast<PySimulation&>().sim.model().failure_time(), self, false);
          },
          "(E,) [s] read-only view, inf while an element is intact")
      .def_property_readonly(
          "intact",
          [](const PySimulation& s) {
            const Model& model = s.sim.model();
            py::array_t<bool> a(static_cast<py::ssize_t>(model.NumElements()));
            auto r = a.mutable_unchecked<1>();
            for (std::size_t e = 0; e < model.NumElements(); ++e) r(e) = model.IsIntact(e);
            return a;
          },
          "(E,) bool, a copy")
      .def_property_readonly(
          "failures",
          [](const PySimulation& s) {
            py::list out;
            for (const FailureEvent& f : s.sim.model().failures())
              out.append(py::make_tuple(f.time, f.element, ToString(f.cause)));
            return out;
          },
          "[(time, element, cause)] in the order they happened (removals included)")
      .def(
          "set_positions",
          [](PySimulation& s, py::array_t<double, py::array::c_style | py::array::forcecast> x) {
            CopyInto(s.sim.model().nodes().x, x, "set_positions");
            s.sim.integrator().Restart(s.sim.model());
          },
          "x"_a, "Copies (N, 3) positions in and restarts the integrator's history")
      .def(
          "set_velocities",
          [](PySimulation& s, py::array_t<double, py::array::c_style | py::array::forcecast> v) {
            CopyInto(s.sim.model().nodes().v, v, "set_velocities");
            s.sim.integrator().Restart(s.sim.model());
          },
          "v"_a, "Copies (N, 3) velocities in and restarts the integrator's history")
      .def(
          "set_angular_velocities",
          [](PySimulation& s, py::array_t<double, py::array::c_style | py::array::forcecast> w) {
            CopyInto(s.sim.model().nodes().w, w, "set_angular_velocities");
            s.sim.integrator().Restart(s.sim.model());
          },
          "w"_a, "Copies (N, 3) angular velocities in and restarts the integrator's history")
      .def(
          "restart_integrator", [](PySimulation& s) { s.sim.integrator().Restart(s.sim.model()); },
          "Rebuilds the integrator's history from the current state (after writing into views)")
      .def(
          "remove_columns", [](PySimulation& s) { s.sim.RemoveColumns(); },
          "Removes the [protocol]'s columns now (their elements, cause \"removed\")")
      .def(
          "record_service_moments", [](PySimulation& s) { s.sim.model().RecordServiceMoments(); },
          "Records the current moments' signs as the service state (asymmetric reinforcement, "
          "psi < 1), as the protocol does at the equilibrium")
      .def_property_readonly("removal_elements",
                             [](const PySimulation& s) { return s.sim.removal_elements(); })
      .def(
          "energies",
          [](const PySimulation& s) { return EnergiesDict(s.sim.model().ComputeEnergies()); },
          "Energies of the current state [J] (run_records.hpp's Energies, and their total)")
      .def("__repr__", [](const PySimulation& s) {
        std::ostringstream os;
        os << "<rubble.Simulation " << s.sim.model().NumNodes() << " nodes, "
           << ToString(s.sim.options().integrator) << ", t = " << s.sim.time() << " s, "
           << s.sim.steps() << " steps>";
        return os.str();
      });

  py::class_<PyRunFile>(m, "RunFile", "A run file read through the engine's RunReader")
      .def(py::init<const py::object&>(), "path"_a)
      .def("__len__", [](const PyRunFile& f) { return f.get().NumFrames(); })
      .def_property_readonly("num_frames", [](const PyRunFile& f) { return f.get().NumFrames(); })
      .def("frame", &ReadFrame, "k"_a, "Frame k (negative: from the end) as a dict of arrays")
      .def("__getitem__", &ReadFrame)
      .def_property_readonly("times",
                             [](const PyRunFile& f) {
                               std::vector<double> t = f.get().Times();
                               return py::array_t<double>(static_cast<py::ssize_t>(t.size()),
                                                          t.data());
                             })
      .def_property_readonly("status", [](const PyRunFile& f) { return f.get().StatusText(); })
      .def_property_readonly("path", [](const PyRunFile& f) { return f.get().path(); })
      .def_property_readonly("attributes",
                             [](const PyRunFile& f) {
                               py::dict d;
                               for (const RunAttribute& a : f.get().Attributes()) {
                                 if (a.is_string) {
                                   d[py::str(a.name)] = a.text;
                                 } else {
                                   d[py::str(a.name)] = a.number;
                                 }
                               }
                               return d;
                             })
      .def(
          "energies",
          [](const PyRunFile& f) {
            const std::vector<Energies> e = f.get().ReadEnergies();
            py::dict d;
            for (const EnergyField& field : kEnergyFields) {
              py::array_t<double> a(static_cast<py::ssize_t>(e.size()));
              auto r = a.mutable_unchecked<1>();
              for (std::size_t k = 0; k < e.size(); ++k) r(k) = e[k].*field.member;
              d[field.name] = a;
            }
            py::array_t<double> total(static_cast<py::ssize_t>(e.size()));
            auto r = total.mutable_unchecked<1>();
            for (std::size_t k = 0; k < e.size(); ++k) r(k) = e[k].Total();
            d["total"] = total;
            return d;
          },
          "Every frame's energies [J], one array per term and their total, as /energy/*")
      // The plastic law's final /elements/failure_cause (codes: rubble.words["failure_cause"]);
      // None for files of the elastic law.
      .def_property_readonly("failure_cause",
                             [](const PyRunFile& f) -> py::object {
                               if (!f.get().HasFailureCause()) return py::none();
                               const std::vector<std::int8_t> c = f.get().ReadFailureCause();
                               return py::array_t<std::int8_t>(static_cast<py::ssize_t>(c.size()),
                                                               c.data());
                             })
      // The frame generator's classification of the elements (/elements/member_kind, codes as
      // rubble.words["member_kind"], and /elements/storey); None for explicit scenes.
      .def_property_readonly("element_kind",
                             [](const PyRunFile& f) -> py::object {
                               const RunStatic& s = f.get().Static();
                               if (!s.has_frame) return py::none();
                               return VectorView(s.element_kind, py::none(), false).attr("copy")();
                             })
      .def_property_readonly(
          "element_storey",
          [](const PyRunFile& f) -> py::object {
            const RunStatic& s = f.get().Static();
            if (!s.has_frame) return py::none();
            return VectorView(s.element_storey, py::none(), false).attr("copy")();
          })
      // The static part: copies (the reader's buffers go with close()).
      .def_property_readonly("num_nodes",
                             [](const PyRunFile& f) { return f.get().Static().NumNodes(); })
      .def_property_readonly("num_elements",
                             [](const PyRunFile& f) { return f.get().Static().NumElements(); })
      .def_property_readonly(
          "node_id",
          [](const PyRunFile& f) { return py::array(py::cast(f.get().Static().node_id)); })
      .def_property_readonly(
          "masses",
          [](const PyRunFile& f) {
            return VectorView(f.get().Static().mass, py::none(), false).attr("copy")();
          })
      .def_property_readonly(
          "radii",
          [](const PyRunFile& f) {
            return VectorView(f.get().Static().radius, py::none(), false).attr("copy")();
          })
      .def_property_readonly(
          "initial_positions",
          [](const PyRunFile& f) {
            return Vec3View(f.get().Static().initial_position, py::none(), false).attr("copy")();
          })
      .def_property_readonly(
          "connectivity",
          [](const PyRunFile& f) {
            return PairView(f.get().Static().connectivity, py::none()).attr("copy")();
          })
      .def_property_readonly(
          "rest_length",
          [](const PyRunFile& f) {
            return VectorView(f.get().Static().rest_length, py::none(), false).attr("copy")();
          })
      .def_property_readonly("scene_text",
                             [](const PyRunFile& f) { return f.get().Static().scene_text; })
      .def_property_readonly("integrator",
                             [](const PyRunFile& f) { return f.get().Static().integrator; })
      .def_property_readonly("dt", [](const PyRunFile& f) { return f.get().Static().dt; })
      .def_property_readonly("has_frame",
                             [](const PyRunFile& f) { return f.get().Static().has_frame; })
      .def("close", [](PyRunFile& f) { f.reader.reset(); })
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PyRunFile& f, py::args) { f.reader.reset(); });

  py::class_<PyRunWriter>(m, "RunWriter", "Writes a run file frame by frame from a Simulation")
      .def(py::init<const py::object&, PySimulation&>(), "path"_a, "simulation"_a)
      .def(
          "append",
          [](PyRunWriter& w, const PySimulation& s) {
            s.sim.FillFrame(w.frame);
            w.get().Append(w.frame);
          },
          "simulation"_a, "Appends the simulation's current state as a frame (and flushes)")
      .def(
          "set_attribute",
          [](PyRunWriter& w, const std::string& name, const py::object& value) {
            if (py::isinstance<py::str>(value)) {
              w.get().SetAttribute(name, value.cast<std::string>());
            } else {
              w.get().SetAttribute(name, value.cast<double>());
            }
          },
          "name"_a, "value"_a, "A root attribute, e.g. removal_time (docs/hdf5-schema.md)")
      .def_property_readonly("num_frames", [](PyRunWriter& w) { return w.get().NumFrames(); })
      .def(
          "close",
          [](PyRunWriter& w, const std::string& status) {
            if (w.writer) w.writer->Close(status);
            w.writer.reset();
          },
          "status"_a = "completed")
      .def("__enter__", [](py::object self) { return self; })
      .def("__exit__", [](PyRunWriter& w, py::object type, py::object, py::object) {
        if (w.writer) w.writer->Close(type.is_none() ? "completed" : "interrupted");
        w.writer.reset();
      });

  m.def("_analyze_text", &AnalyzeText, "path"_a, "frame"_a = -1, "history"_a = true,
        "drop_threshold"_a = py::none(), "rest_speed"_a = py::none(),
        "ground_tolerance"_a = py::none(), "bins_per_decade"_a = 5, "json"_a = true,
        "debris_cell"_a = analysis::DebrisOptions{}.cell);

  m.def("_sweep_text", &SweepText, "sweep_file"_a, "out_dir"_a, "jobs"_a, "rubble_exe"_a,
        "boundary"_a = "", "quiet"_a = true);
  m.def("_study", &Study, "study_file"_a, "out_dir"_a, "jobs"_a, "quick"_a, "rubble_exe"_a,
        "quiet"_a = true);

  // The words the engine writes for its outcomes and codes (outcomes.hpp), for the tables'
  // categorical columns (rubble/tables.py) and for looking codes up.
  m.attr("_words") = py::dict(
      "run_status"_a = Words(kRunStatuses), "end_phase"_a = Words(kEndPhases),
      "service_status"_a = Words(kServiceStatuses), "collapse_class"_a = Words(kCollapseClasses),
      "stability_mode"_a = Words(kStabilityModes), "failure_cause"_a = CodeWords(kFailureCauses),
      "member_kind"_a = CodeWords(kMemberKinds));
}
