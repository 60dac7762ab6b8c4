// Run files (engine/runfile: run_writer, run_reader, xdmf): round trip, schema checks on
// bad files, survival of a SIGKILL mid-run, an independent h5py read, the XDMF sidecar and
// `rubble info`.
#include "rubble/engine/run_file.hpp"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <sstream>
#include <string>

#if __has_include(<hdf5.h>)
#include <hdf5.h>
#else
#include <hdf5/serial/hdf5.h>
#endif

#include <nlohmann/json.hpp>

#include "common/test_files.hpp"

namespace rubble {
namespace {

namespace fs = std::filesystem;

// A scratch folder per test, removed afterwards.
class RunFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("rubble_run_file_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  fs::path dir_;
};

RunStatic MakeStatic(std::size_t n, std::size_t e, bool has_frame, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.1, 10.0);
  RunStatic run;
  run.scene_text = "# scene\n[simulation]\nt_end = 1.0\nname = \"caf\xc3\xa9 & <frame>\"\n";
  run.scene_path = "scenes/test.toml";
  run.integrator = "gear5";
  run.dt = 1.25e-5;
  run.dt_estimate = 2.5e-5;
  for (std::size_t i = 0; i < n; ++i) {
    run.node_id.push_back(static_cast<std::int64_t>(100 + 3 * i));
    run.mass.push_back(u(rng));
    run.radius.push_back(u(rng) * 0.01);
    run.inertia.push_back(u(rng) * 1e-3);
    run.support.push_back(static_cast<std::int8_t>(i % 3));
    run.initial_position.emplace_back(u(rng), u(rng), u(rng));
    if (has_frame) {
      run.node_kind.push_back(static_cast<std::int8_t>(i % 3));
      run.node_storey.push_back(static_cast<std::int32_t>(i % 4));
      run.node_panel.push_back(i % 2 == 0 ? -1 : static_cast<std::int32_t>(i));
    }
  }
  for (std::size_t j = 0; j < e; ++j) {
    run.connectivity.push_back(static_cast<std::int32_t>(j % n));
    run.connectivity.push_back(static_cast<std::int32_t>((j + 1) % n));
    run.rest_length.push_back(u(rng));
    if (has_frame) {
      run.element_kind.push_back(static_cast<std::int8_t>(j % 3));
      run.element_storey.push_back(static_cast<std::int32_t>(1 + j % 4));
    }
  }
  run.has_frame = has_frame;
  if (has_frame) {
    run.frame.cells_x = 3;
    run.frame.cells_y = 2;
    run.frame.storeys = 5;
    run.frame.L = 4.5;
    run.frame.beta = 0.25;
    run.frame.n_column = 2;
    run.frame.n_beam = 3;
    run.frame.live_load = 700.5;
    run.frame.concrete.name = "C25";
    run.frame.concrete.E = 31e9;
  }
  return run;
}

// Frame k: deterministic pseudo-random state; element j fails at t = 0.1 j for j odd.
void MakeFrame(const RunStatic& run, std::int64_t k, Frame& f, unsigned seed = 7) {
  std::mt19937 rng(seed + static_cast<unsigned>(k));
  std::normal_distribution<double> g(0.0, 1.0);
  const std::size_t n = run.NumNodes(), e = run.NumElements();
  f.time = 0.1 * static_cast<double>(k);
  f.step = 1000 * k + 1;
  f.position.resize(n);
  f.velocity.resize(n);
  f.angular_velocity.resize(n);
  f.orientation.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    f.position[i] = run.initial_position[i] + 1e-3 * Vec3(g(rng), g(rng), g(rng));
    f.velocity[i] = Vec3(g(rng), g(rng), g(rng));
    f.angular_velocity[i] = Vec3(g(rng), g(rng), g(rng));
    f.orientation[i] = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
  }
  f.failure_time.assign(e, kInf);
  for (std::size_t j = 1; j < e; j += 2) {
    const double t_fail = 0.1 * static_cast<double>(j) - 0.05;
    if (t_fail <= f.time) f.failure_time[j] = t_fail;
  }
  f.energies.kinetic = 1.0 + static_cast<double>(k);
  f.energies.elastic = 2.5;
  f.energies.gravitational = -3.0 * static_cast<double>(k);
  f.energies.external = 0.125;
  f.energies.damping = 0.01 * static_cast<double>(k);
  f.energies.plastic = 1e-3;
  f.energies.contact_elastic = 2e-4;
  f.energies.contact_dissipated = 3e-5;
  f.energies.removed = 4e-6 * static_cast<double>(k);
}

void ExpectFramesEqual(const Frame& a, const Frame& b) {
  EXPECT_EQ(a.time, b.time);
  EXPECT_EQ(a.step, b.step);
  ASSERT_EQ(a.position.size(), b.position.size());
  for (std::size_t i = 0; i < a.position.size(); ++i) {
    EXPECT_EQ(a.position[i], b.position[i]) << i;
    EXPECT_EQ(a.velocity[i], b.velocity[i]) << i;
    EXPECT_EQ(a.angular_velocity[i], b.angular_velocity[i]) << i;
    EXPECT_EQ(a.orientation[i].coeffs(), b.orientation[i].coeffs()) << i;
  }
  EXPECT_EQ(a.energies.kinetic, b.energies.kinetic);
  EXPECT_EQ(a.energies.elastic, b.energies.elastic);
  EXPECT_EQ(a.energies.gravitational, b.energies.gravitational);
  EXPECT_EQ(a.energies.external, b.energies.external);
  EXPECT_EQ(a.energies.damping, b.energies.damping);
  EXPECT_EQ(a.energies.plastic, b.energies.plastic);
  EXPECT_EQ(a.energies.contact_elastic, b.energies.contact_elastic);
  EXPECT_EQ(a.energies.contact_dissipated, b.energies.contact_dissipated);
  EXPECT_EQ(a.energies.removed, b.energies.removed);
}

void WriteRun(const std::string& path, const RunStatic& run, int frames,
              const std::string& status = "completed") {
  RunWriter writer(path, run);
  Frame f;
  for (int k = 0; k < frames; ++k) {
    MakeFrame(run, k, f);
    writer.Append(f);
  }
  writer.Close(status);
}

using rubble::test::ReadText;

// Runs `command` through the shell; returns its exit status and appends its stdout to `out`.
int RunCommand(const std::string& command, std::string* out) {
  FILE* p = ::popen(command.c_str(), "r");
  if (p == nullptr) return -1;
  char buffer[4096];
  std::size_t got;
  while ((got = std::fread(buffer, 1, sizeof buffer, p)) > 0) {
    if (out != nullptr) out->append(buffer, got);
  }
  const int status = ::pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// A python3 that has h5py, or "" (the Debian one first: a pyenv python3 on PATH may lack it).
std::string PythonWithH5py() {
  for (const char* py : {"/usr/bin/python3", "python3"}) {
    if (RunCommand(std::string(py) + " -c 'import h5py' >/dev/null 2>&1", nullptr) == 0) return py;
  }
  return "";
}

std::string CheckScript() { return std::string(RUBBLE_SOURCE_DIR) + "/scripts/check_run_file.py"; }

// Message of the InputError that opening `path` throws; fails the test when none is thrown.
std::string OpenError(const std::string& path) {
  try {
    RunReader reader(path);
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not an InputError: " << e.what();
    return e.what();
  }
  ADD_FAILURE() << path << " opened without error";
  return "";
}

void ExpectOneLineNamingFile(const std::string& message, const std::string& path) {
  EXPECT_EQ(message.rfind(path + ": ", 0), 0u) << message;
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

TEST_F(RunFileTest, RoundTripIsBitExact) {
  const RunStatic run = MakeStatic(7, 9, /*has_frame=*/true);
  const std::string path = Path("run.h5");
  constexpr int kFrames = 6;
  {
    RunWriter writer(path, run);
    EXPECT_EQ(writer.path(), path);
    EXPECT_EQ(writer.xdmf_path(), Path("run.xmf"));
    Frame f;
    for (int k = 0; k < kFrames; ++k) {
      MakeFrame(run, k, f);
      writer.Append(f);
      EXPECT_EQ(writer.NumFrames(), k + 1);
    }
    writer.SetAttribute("end_phase", "collapse");
    writer.SetAttribute("collapse_time", 0.375);
    EXPECT_THROW(writer.SetAttribute("status", "x"), std::invalid_argument);
    writer.Close("completed");
  }
  RunReader reader(path);
  EXPECT_EQ(reader.path(), path);
  EXPECT_EQ(reader.Status(), RunStatus::kCompleted);
  ASSERT_EQ(reader.NumFrames(), kFrames);
  const RunStatic& s = reader.Static();
  EXPECT_EQ(s.scene_text, run.scene_text);
  EXPECT_EQ(s.scene_path, run.scene_path);
  EXPECT_EQ(s.integrator, run.integrator);
  EXPECT_EQ(s.dt, run.dt);
  EXPECT_EQ(s.dt_estimate, run.dt_estimate);
  EXPECT_EQ(s.node_id, run.node_id);
  EXPECT_EQ(s.mass, run.mass);
  EXPECT_EQ(s.radius, run.radius);
  EXPECT_EQ(s.inertia, run.inertia);
  EXPECT_EQ(s.support, run.support);
  EXPECT_EQ(s.initial_position, run.initial_position);
  EXPECT_EQ(s.connectivity, run.connectivity);
  EXPECT_EQ(s.rest_length, run.rest_length);
  ASSERT_TRUE(s.has_frame);
  EXPECT_EQ(s.node_kind, run.node_kind);
  EXPECT_EQ(s.node_storey, run.node_storey);
  EXPECT_EQ(s.node_panel, run.node_panel);
  EXPECT_EQ(s.element_kind, run.element_kind);
  EXPECT_EQ(s.element_storey, run.element_storey);
  EXPECT_EQ(s.frame.cells_x, 3);
  EXPECT_EQ(s.frame.cells_y, 2);
  EXPECT_EQ(s.frame.storeys, 5);
  EXPECT_EQ(s.frame.L, 4.5);
  EXPECT_EQ(s.frame.H, run.frame.H);
  EXPECT_EQ(s.frame.beta, 0.25);
  EXPECT_EQ(s.frame.delta_b, run.frame.delta_b);
  EXPECT_EQ(s.frame.rho_s, run.frame.rho_s);
  EXPECT_EQ(s.frame.live_load, 700.5);
  EXPECT_EQ(s.frame.n_column, 2);
  EXPECT_EQ(s.frame.n_beam, 3);
  EXPECT_EQ(s.frame.concrete.name, "C25");
  EXPECT_EQ(s.frame.concrete.E, 31e9);
  EXPECT_EQ(s.frame.concrete.eps_us, run.frame.concrete.eps_us);

  const std::vector<double> times = reader.Times();
  ASSERT_EQ(times.size(), static_cast<std::size_t>(kFrames));
  const std::vector<Energies> energies = reader.ReadEnergies();
  ASSERT_EQ(energies.size(), static_cast<std::size_t>(kFrames));
  Frame want, got, last;
  MakeFrame(run, kFrames - 1, last);
  for (int k = 0; k < kFrames; ++k) {
    MakeFrame(run, k, want);
    reader.ReadFrame(k, got);
    ExpectFramesEqual(got, want);
    EXPECT_EQ(times[k], want.time);
    EXPECT_EQ(energies[k].Total(), want.energies.Total());
    EXPECT_EQ(energies[k].removed, want.energies.removed);
    // failure_time is the final one; comparing with the frame time gives the intact set.
    EXPECT_EQ(got.failure_time, last.failure_time);
    for (std::size_t j = 0; j < got.failure_time.size(); ++j) {
      EXPECT_EQ(got.failure_time[j] <= got.time, want.failure_time[j] <= want.time) << k << j;
    }
  }
  EXPECT_THROW(reader.ReadFrame(kFrames, got), std::out_of_range);
  EXPECT_THROW(reader.ReadFrame(-1, got), std::out_of_range);

  EXPECT_EQ(reader.StringAttribute("end_phase"), "collapse");
  EXPECT_EQ(reader.NumberAttribute("collapse_time"), 0.375);
  EXPECT_EQ(reader.NumberAttribute("format_version"), kRunFileFormatVersion);
  EXPECT_FALSE(reader.StringAttribute("rubble_version").value_or("").empty());
  EXPECT_FALSE(reader.StringAttribute("no_such").has_value());
  bool saw_end_phase = false;
  for (const RunAttribute& a : reader.Attributes()) {
    if (a.name == "end_phase") saw_end_phase = a.is_string && a.text == "collapse";
  }
  EXPECT_TRUE(saw_end_phase);
}

TEST_F(RunFileTest, ExplicitSceneHasNoFrameClassification) {
  const RunStatic run = MakeStatic(4, 3, /*has_frame=*/false);
  const std::string path = Path("explicit.h5");
  WriteRun(path, run, 2);
  RunReader reader(path);
  EXPECT_FALSE(reader.Static().has_frame);
  EXPECT_TRUE(reader.Static().node_kind.empty());
  EXPECT_TRUE(reader.Static().element_storey.empty());
  EXPECT_EQ(reader.NumFrames(), 2);
}

TEST_F(RunFileTest, RunWithoutElementsOrFrames) {
  const RunStatic run = MakeStatic(3, 0, /*has_frame=*/false);
  const std::string empty = Path("empty.h5");
  WriteRun(empty, run, 0);
  {
    RunReader reader(empty);
    EXPECT_EQ(reader.NumFrames(), 0);
    EXPECT_TRUE(reader.Times().empty());
    EXPECT_TRUE(reader.ReadEnergies().empty());
  }
  const std::string path = Path("particles.h5");
  WriteRun(path, run, 3);
  RunReader reader(path);
  EXPECT_EQ(reader.Static().NumElements(), 0u);
  ASSERT_EQ(reader.NumFrames(), 3);
  Frame want, got;
  MakeFrame(run, 2, want);
  reader.ReadFrame(2, got);
  ExpectFramesEqual(got, want);
}

TEST_F(RunFileTest, StatusIsRunningThenInterruptedWithoutClose) {
  const RunStatic run = MakeStatic(5, 4, false);
  const std::string path = Path("status.h5");
  {
    RunWriter writer(path, run);
    Frame f;
    MakeFrame(run, 0, f);
    writer.Append(f);
    {
      RunReader during(path);  // readable while the writer has it open
      EXPECT_EQ(during.Status(), RunStatus::kRunning);
      EXPECT_EQ(during.NumFrames(), 1);
    }
    MakeFrame(run, 1, f);
    writer.Append(f);  // closing the reader left the writer's file alone
  }
  RunReader reader(path);
  EXPECT_EQ(reader.Status(), RunStatus::kInterrupted);
  EXPECT_EQ(reader.NumFrames(), 2);
}

TEST_F(RunFileTest, AppendRejectsWrongSizes) {
  const RunStatic run = MakeStatic(5, 4, false);
  RunWriter writer(Path("sizes.h5"), run);
  Frame f;
  MakeFrame(run, 0, f);
  f.failure_time.pop_back();
  EXPECT_THROW(writer.Append(f), std::invalid_argument);
  MakeFrame(run, 0, f);
  f.orientation.pop_back();
  EXPECT_THROW(writer.Append(f), std::invalid_argument);
  EXPECT_EQ(writer.NumFrames(), 0);
}

TEST_F(RunFileTest, CannotCreateGivesInputError) {
  const RunStatic run = MakeStatic(2, 1, false);
  const std::string path = Path("no/such/dir/run.h5");
  try {
    RunWriter writer(path, run);
    ADD_FAILURE() << "created";
  } catch (const InputError& e) {
    ExpectOneLineNamingFile(e.what(), path);
  }
}

TEST_F(RunFileTest, MissingFileIsOneLineInputError) {
  const std::string path = Path("absent.h5");
  const std::string message = OpenError(path);
  ExpectOneLineNamingFile(message, path);
}

TEST_F(RunFileTest, NonHdf5FileIsOneLineInputError) {
  const std::string path = Path("scene.toml");
  std::ofstream(path) << "[simulation]\nt_end = 1\n";
  const std::string message = OpenError(path);
  ExpectOneLineNamingFile(message, path);
  EXPECT_NE(message.find("not an HDF5 file"), std::string::npos) << message;
}

TEST_F(RunFileTest, TruncatedFileIsOneLineInputError) {
  const std::string good = Path("good.h5");
  WriteRun(good, MakeStatic(200, 300, true), 4);
  const auto size = fs::file_size(good);
  for (double fraction : {0.5, 0.9, 0.01}) {
    const std::string cut = Path("cut.h5");
    fs::copy_file(good, cut, fs::copy_options::overwrite_existing);
    fs::resize_file(cut, static_cast<std::uintmax_t>(fraction * static_cast<double>(size)));
    const std::string message = OpenError(cut);
    ExpectOneLineNamingFile(message, cut);
  }
}

TEST_F(RunFileTest, FileFromAnotherProgramIsOneLineInputError) {
  const std::string path = Path("other.h5");
  {
    const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const hsize_t dims[2] = {10, 3};
    const hid_t space = H5Screate_simple(2, dims, nullptr);
    std::vector<double> data(30, 1.5);
    for (const char* name : {"position", "mass", "junk"}) {
      const hid_t d =
          H5Dcreate2(file, name, H5T_IEEE_F64LE, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
      H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data());
      H5Dclose(d);
    }
    H5Sclose(space);
    H5Fclose(file);
  }
  const std::string message = OpenError(path);
  ExpectOneLineNamingFile(message, path);
  EXPECT_NE(message.find("format_version"), std::string::npos) << message;
}

// Opens a copy of a valid run file for editing with the C API.
class EditedRunFile {
 public:
  explicit EditedRunFile(const std::string& path) {
    WriteRun(path, MakeStatic(6, 5, true), 3);
    file_ = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  }
  ~EditedRunFile() { H5Fclose(file_); }
  hid_t file() const { return file_; }

 private:
  hid_t file_;
};

TEST_F(RunFileTest, MissingDatasetIsNamed) {
  const std::string path = Path("no_mass.h5");
  {
    EditedRunFile f(path);
    ASSERT_GE(H5Ldelete(f.file(), "/nodes/mass", H5P_DEFAULT), 0);
  }
  const std::string message = OpenError(path);
  ExpectOneLineNamingFile(message, path);
  EXPECT_EQ(message, path + ": dataset '/nodes/mass': missing");

  const std::string path2 = Path("no_energy.h5");
  {
    EditedRunFile f(path2);
    ASSERT_GE(H5Ldelete(f.file(), "/energy", H5P_DEFAULT), 0);
  }
  EXPECT_EQ(OpenError(path2), path2 + ": dataset '/energy/kinetic': missing");
}

TEST_F(RunFileTest, WrongShapeAndTypeAreNamed) {
  const std::string path = Path("bad_shape.h5");
  {
    EditedRunFile f(path);
    ASSERT_GE(H5Ldelete(f.file(), "/nodes/radius", H5P_DEFAULT), 0);
    const hsize_t dims[1] = {4};
    const hid_t space = H5Screate_simple(1, dims, nullptr);
    const hid_t d = H5Dcreate2(f.file(), "/nodes/radius", H5T_IEEE_F64LE, space, H5P_DEFAULT,
                               H5P_DEFAULT, H5P_DEFAULT);
    H5Dclose(d);
    H5Ldelete(f.file(), "/nodes/support", H5P_DEFAULT);
    const hsize_t n[1] = {6};
    const hid_t space6 = H5Screate_simple(1, n, nullptr);
    H5Dclose(H5Dcreate2(f.file(), "/nodes/support", H5T_IEEE_F32LE, space6, H5P_DEFAULT,
                        H5P_DEFAULT, H5P_DEFAULT));
    H5Sclose(space6);
    H5Sclose(space);
  }
  EXPECT_EQ(OpenError(path), path + ": dataset '/nodes/radius': shape [4], expected [6]");
  {
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    H5Ldelete(file, "/nodes/radius", H5P_DEFAULT);
    const hsize_t n[1] = {6};
    const hid_t space6 = H5Screate_simple(1, n, nullptr);
    const hid_t d = H5Dcreate2(file, "/nodes/radius", H5T_IEEE_F64LE, space6, H5P_DEFAULT,
                               H5P_DEFAULT, H5P_DEFAULT);
    // Written: an unwritten dataset is an error of its own (no rows stored).
    const double radius[6] = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
    H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, radius);
    H5Dclose(d);
    H5Sclose(space6);
    H5Fclose(file);
  }
  EXPECT_EQ(OpenError(path), path + ": dataset '/nodes/support': type float32, expected int8");
}

TEST_F(RunFileTest, DisagreeingFrameAxesUseTheShortest) {
  const std::string path = Path("ragged.h5");
  {
    EditedRunFile f(path);
    const hid_t d = H5Dopen2(f.file(), "/energy/plastic", H5P_DEFAULT);
    const hsize_t dims[1] = {2};
    ASSERT_GE(H5Dset_extent(d, dims), 0);
    H5Dclose(d);
  }
  RunReader reader(path);
  EXPECT_EQ(reader.NumFrames(), 2);
  EXPECT_EQ(reader.Times().size(), 2u);
}

// Child: writes frames forever and reports each Append on `fd`. Never returns.
[[noreturn]] void WriteUntilKilled(const std::string& path, int fd) {
  try {
    const RunStatic run = MakeStatic(3000, 4000, true);
    RunWriter writer(path, run);
    Frame f;
    for (std::int64_t k = 0;; ++k) {
      MakeFrame(run, k, f);
      writer.Append(f);
      const char byte = 1;
      if (::write(fd, &byte, 1) != 1) ::_exit(3);
    }
  } catch (...) {
    ::_exit(2);
  }
}

TEST_F(RunFileTest, SurvivesSigkillMidRun) {
  const std::string python = PythonWithH5py();
  constexpr int kRepeats = 12;
  for (int repeat = 0; repeat < kRepeats; ++repeat) {
    const std::string path = Path("killed" + std::to_string(repeat) + ".h5");
    int fds[2];
    ASSERT_EQ(::pipe(fds), 0);
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::close(fds[0]);
      WriteUntilKilled(path, fds[1]);
    }
    ::close(fds[1]);
    const int wanted = 3 + repeat % 6;
    int appended = 0;
    char byte;
    while (appended < wanted && ::read(fds[0], &byte, 1) == 1) ++appended;
    ASSERT_EQ(appended, wanted) << "the writer died by itself";
    // Kill at points spread over the next Append (packing, HDF5's writes, the flush: ~10-20 ms
    // here), up to 27.5 ms after the last one returned.
    ::usleep(static_cast<useconds_t>(2500 * repeat));
    ASSERT_EQ(::kill(pid, SIGKILL), 0);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status));
    while (::read(fds[0], &byte, 1) == 1) ++appended;  // Appends done before the kill landed
    ::close(fds[0]);

    RunReader reader(path);
    EXPECT_EQ(reader.Status(), RunStatus::kRunning);
    EXPECT_GE(reader.NumFrames(), appended) << "repeat " << repeat;
    EXPECT_LE(reader.NumFrames(), appended + 1) << "repeat " << repeat;
    const RunStatic run = MakeStatic(3000, 4000, true);
    Frame want, got;
    for (std::int64_t k : {std::int64_t{0}, reader.NumFrames() - 1}) {
      MakeFrame(run, k, want);
      reader.ReadFrame(k, got);
      ExpectFramesEqual(got, want);
    }
    // h5py by the schema's rule (docs/hdf5-schema.md, "What survives a crash") finds the same
    // frames. Not the sidecar's views: a kill while H5Fflush writes the metadata can leave the
    // /xdmf group unreadable (HDF5 1.10 writes metadata without journaling; measured: 2 of 180
    // kills at uniformly random points, with HDF5's own filters as with the packed rows;
    // docs/RELIABILITY.md). RunReader does not read them; the sidecar tests below check them.
    if (!python.empty()) {
      std::string out;
      ASSERT_EQ(RunCommand(python + " " + CheckScript() + " " + path + " 2>&1", &out), 0) << out;
      EXPECT_NE(out.find("\"frames\": " + std::to_string(reader.NumFrames())), std::string::npos)
          << out;
    }
  }
  if (python.empty()) GTEST_SKIP() << "python3 with h5py not found; checked with RunReader only";
}

TEST_F(RunFileTest, H5pyReadsTheFileAndTheSidecar) {
  const std::string python = PythonWithH5py();
  if (python.empty()) GTEST_SKIP() << "python3 with h5py not found";
  const std::string path = Path("h5py.h5");
  WriteRun(path, MakeStatic(10, 12, true), 5);
  std::string out;
  ASSERT_EQ(RunCommand(python + " " + CheckScript() + " --xdmf " + path, &out), 0) << out;
  EXPECT_NE(out.find("\"frames\": 5"), std::string::npos) << out;
  EXPECT_NE(out.find("\"xdmf_grids\": 5"), std::string::npos) << out;
  EXPECT_NE(out.find("\"status\": \"completed\""), std::string::npos) << out;
  // Orientation is stored (w, x, y, z) and the scene text round-trips as a str.
  const std::string probe =
      python + " -c \"import h5py; f = h5py.File('" + path +
      "', 'r'); print(repr(f['nodes/orientation'][2, 3, 0]), f.attrs['scene'].count('caf'))\"";
  out.clear();
  ASSERT_EQ(RunCommand(probe, &out), 0) << out;
  Frame want;
  MakeFrame(MakeStatic(10, 12, true), 2, want);
  EXPECT_NEAR(std::stod(out), want.orientation[3].w(), 1e-15) << out;
  EXPECT_NE(out.find(" 1"), std::string::npos) << out;
}

TEST_F(RunFileTest, SidecarListsEveryFrame) {
  const RunStatic run = MakeStatic(8, 7, true);
  const std::string path = Path("side.h5");
  RunWriter writer(path, run);
  Frame f;
  for (int k = 0; k < 4; ++k) {
    const std::string xmf = ReadText(Path("side.xmf"));
    // Complete document after every Append, with one grid per frame so far.
    EXPECT_EQ(xmf.substr(xmf.size() - 8), "</Xdmf>\n");
    std::size_t grids = 0;
    for (std::size_t at = xmf.find("<Grid Name=\"frame_"); at != std::string::npos;
         at = xmf.find("<Grid Name=\"frame_", at + 1)) {
      ++grids;
    }
    EXPECT_EQ(grids, static_cast<std::size_t>(k));
    MakeFrame(run, k, f);
    writer.Append(f);
  }
  writer.Close("completed");
  const std::string xmf = ReadText(Path("side.xmf"));
  EXPECT_NE(xmf.find("CollectionType=\"Temporal\""), std::string::npos);
  EXPECT_NE(xmf.find("TopologyType=\"Polyline\""), std::string::npos);
  // Frame 3 of the positions: a whole dataset, the virtual view of that row.
  EXPECT_NE(xmf.find("Dimensions=\"8 3\" NumberType=\"Float\" Precision=\"8\" "
                     "Format=\"HDF\">side.h5:/xdmf/frame_000003/position</DataItem>"),
            std::string::npos)
      << xmf;
  EXPECT_NE(xmf.find("Name=\"intact\""), std::string::npos);
  EXPECT_NE(xmf.find("<Time Value=\"0.30000000000000004\"/>"), std::string::npos);
  // Every view reads as its frame of the series.
  const hid_t file = H5Fopen(Path("side.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  for (int k = 0; k < 4; ++k) {
    MakeFrame(run, k, f);
    char name[64];
    std::snprintf(name, sizeof name, "/xdmf/frame_%06d/velocity", k);
    const hid_t view = H5Dopen2(file, name, H5P_DEFAULT);
    ASSERT_GE(view, 0) << name;
    const hid_t dcpl = H5Dget_create_plist(view);
    EXPECT_EQ(H5Pget_layout(dcpl), H5D_VIRTUAL) << name;
    H5Pclose(dcpl);
    std::vector<double> v(3 * f.velocity.size());
    ASSERT_GE(H5Dread(view, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
    for (std::size_t i = 0; i < f.velocity.size(); ++i) {
      for (int c = 0; c < 3; ++c) EXPECT_EQ(v[3 * i + c], f.velocity[i][c]) << name << " " << i;
    }
    H5Dclose(view);
  }
  H5Fclose(file);
}

// `rubble info` on a good file (text and JSON) and on a bad one.
TEST_F(RunFileTest, RubbleInfo) {
  const std::string binary = RUBBLE_BINARY;
  if (!fs::exists(binary)) GTEST_SKIP() << "no rubble binary at " << binary;
  const std::string path = Path("info.h5");
  {
    const RunStatic run = MakeStatic(6, 5, true);
    RunWriter writer(path, run);
    Frame f;
    for (int k = 0; k < 4; ++k) {
      MakeFrame(run, k, f);
      writer.Append(f);
    }
    writer.SetAttribute("end_phase", "arrest");
    writer.Close("completed");
  }
  std::string out;
  ASSERT_EQ(RunCommand(binary + " info " + path, &out), 0) << out;
  for (const char* want : {"format version", "completed", "gear5", "scenes/test.toml", "frames",
                           "end_phase", "arrest", "cells_x", "kinetic", "drift"}) {
    EXPECT_NE(out.find(want), std::string::npos) << want << " in\n" << out;
  }
  out.clear();
  ASSERT_EQ(RunCommand(binary + " info --json " + path, &out), 0) << out;
  const nlohmann::json info = nlohmann::json::parse(out);  // throws unless valid JSON
  EXPECT_EQ(info.at("frames"), 4) << out;
  EXPECT_EQ(info.at("status"), "completed") << out;
  EXPECT_EQ(info.at("integrator"), "gear5") << out;
  EXPECT_EQ(info.at("attributes").at("end_phase"), "arrest") << out;
  EXPECT_EQ(info.at("failed_elements"), 2);  // elements 1 and 3 fail at t = 0.05 and 0.25
  EXPECT_EQ(info.at("removed_elements"), 0);
  // With failure causes, an element the protocol removed (the column) is not a failure.
  AddFailureCause(path, {0, static_cast<std::int8_t>(FailureCause::kRemoved), 0,
                         static_cast<std::int8_t>(FailureCause::kRotation), 0});
  out.clear();
  ASSERT_EQ(RunCommand(binary + " info --json " + path, &out), 0) << out;
  const nlohmann::json with_causes = nlohmann::json::parse(out);
  EXPECT_EQ(with_causes.at("failed_elements"), 1) << out;
  EXPECT_EQ(with_causes.at("removed_elements"), 1) << out;
  out.clear();
  ASSERT_EQ(RunCommand(binary + " info " + path, &out), 0) << out;
  EXPECT_NE(out.find("1 of 5 by t = 0.3 s (and 1 removed by the protocol)"), std::string::npos)
      << out;
  EXPECT_TRUE(info.at("energies").is_object()) << out;
  EXPECT_TRUE(info.at("frame").at("cells_x").is_number_integer()) << out;
  EXPECT_TRUE(info.at("frame").at("concrete_name").is_string()) << out;

  const std::string bad = Path("bad.h5");
  std::ofstream(bad) << "not hdf5\n";
  const std::string err_path = Path("stderr.txt");
  EXPECT_EQ(RunCommand(binary + " info " + bad + " 2>" + err_path, nullptr), 2);
  const std::string err = ReadText(err_path);
  EXPECT_EQ(err.rfind("rubble: error: " + bad + ": ", 0), 0u) << err;
  EXPECT_EQ(err.find('\n'), err.size() - 1) << err;
  out.clear();
  EXPECT_EQ(RunCommand(binary + " info --help", &out), 0);
  EXPECT_NE(out.find("--json"), std::string::npos) << out;
}

// The plastic law's element data of frame k: the failure causes so far (element j fails by
// cause 1 + j % 4 as in MakeFrame), damage and plastic with a NaN (the writer's fill value).
void AddPlasticData(const RunStatic& run, Frame& f) {
  const std::size_t e = run.NumElements();
  f.failure_cause.assign(e, 0);
  f.damage.resize(e);
  f.plastic.resize(e);
  for (std::size_t j = 0; j < e; ++j) {
    if (f.failure_time[j] <= f.time) f.failure_cause[j] = static_cast<std::int8_t>(1 + j % 4);
    f.damage[j] = std::min(1.0, f.time + 0.01 * static_cast<double>(j));
    f.plastic[j] = j == 2 ? std::nan("") : 1e-3 * static_cast<double>(j) * f.time;
  }
}

void WritePlasticRun(const std::string& path, RunStatic run, int frames, int threads = 1) {
  run.has_plasticity = true;
  RunWriterOptions options;
  options.threads = threads;
  RunWriter writer(path, run, options);
  Frame f;
  for (int k = 0; k < frames; ++k) {
    MakeFrame(run, k, f);
    AddPlasticData(run, f);
    writer.Append(f);
  }
  writer.Close("completed");
}

// NaN-aware equality of two series rows.
void ExpectSameValues(const std::vector<double>& got, const std::vector<double>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t j = 0; j < got.size(); ++j) {
    if (std::isnan(want[j])) {
      EXPECT_TRUE(std::isnan(got[j])) << j;
    } else {
      EXPECT_EQ(got[j], want[j]) << j;
    }
  }
}

TEST_F(RunFileTest, PlasticLawDataRoundTrip) {
  const RunStatic run = MakeStatic(7, 9, /*has_frame=*/true);
  const std::string path = Path("plastic.h5");
  constexpr int kFrames = 5;
  WritePlasticRun(path, run, kFrames);
  RunReader reader(path);
  ASSERT_EQ(reader.NumFrames(), kFrames);
  EXPECT_TRUE(reader.Static().has_plasticity);
  EXPECT_TRUE(reader.HasFailureCause());
  EXPECT_TRUE(reader.HasDamage());
  EXPECT_TRUE(reader.HasPlastic());
  Frame want, last, got;
  MakeFrame(run, kFrames - 1, last);
  AddPlasticData(run, last);
  // failure_cause is the final one, like failure_time.
  EXPECT_EQ(reader.ReadFailureCause(), last.failure_cause);
  std::vector<double> damage, plastic;
  std::vector<Vec3> position;
  for (int k = 0; k < kFrames; ++k) {
    MakeFrame(run, k, want);
    AddPlasticData(run, want);
    reader.ReadDamage(k, damage);
    reader.ReadPlastic(k, plastic);
    ExpectSameValues(damage, want.damage);
    ExpectSameValues(plastic, want.plastic);
    reader.ReadPositions(k, position);
    EXPECT_EQ(position, want.position);
    reader.ReadFrame(k, got);
    ExpectFramesEqual(got, want);
    EXPECT_EQ(got.failure_cause, last.failure_cause);
    ExpectSameValues(got.damage, want.damage);
    ExpectSameValues(got.plastic, want.plastic);
  }
  EXPECT_THROW(reader.ReadDamage(kFrames, damage), std::out_of_range);
  EXPECT_THROW(reader.ReadPositions(-1, position), std::out_of_range);
}

// The writer packs the frames' compressed rows itself (shuffle and deflate, on its threads,
// engine/runfile/src/row_packer.hpp) and writes them as chunks: the datasets still declare HDF5's
// shuffle and deflate filters with one frame per chunk, and HDF5's reader, unshuffling and
// inflating with its own code, gives back every value bit for bit at any thread count.
TEST_F(RunFileTest, PackedFramesDecodeThroughHdf5sOwnFilters) {
  RunStatic run = MakeStatic(301, 517, /*has_frame=*/true, /*seed=*/3);
  run.has_plasticity = true;
  constexpr int kFrames = 4;
  for (int threads : {1, 3}) {
    const std::string path = Path("packed" + std::to_string(threads) + ".h5");
    WritePlasticRun(path, run, kFrames, threads);
    {
      RunReader reader(path);
      ASSERT_EQ(reader.NumFrames(), kFrames);
      Frame want, got;
      for (int k = 0; k < kFrames; ++k) {
        MakeFrame(run, k, want);
        AddPlasticData(run, want);
        reader.ReadFrame(k, got);
        ExpectFramesEqual(got, want);
        ExpectSameValues(got.damage, want.damage);
        ExpectSameValues(got.plastic, want.plastic);
      }
    }
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(file, 0);
    const std::pair<const char*, std::vector<hsize_t>> series[] = {
        {"/nodes/position", {1, 301, 3}}, {"/nodes/orientation", {1, 301, 4}},
        {"/nodes/velocity", {1, 301, 3}}, {"/nodes/angular_velocity", {1, 301, 3}},
        {"/elements/damage", {1, 517}},   {"/elements/plastic", {1, 517}},
        {"/elements/intact", {1, 517}}};
    for (const auto& [name, chunk] : series) {
      const hid_t dset = H5Dopen2(file, name, H5P_DEFAULT);
      ASSERT_GE(dset, 0) << name;
      const hid_t dcpl = H5Dget_create_plist(dset);
      std::vector<hsize_t> got_chunk(chunk.size());
      EXPECT_EQ(H5Pget_chunk(dcpl, static_cast<int>(chunk.size()), got_chunk.data()),
                static_cast<int>(chunk.size()))
          << name;
      EXPECT_EQ(got_chunk, chunk) << name;
      ASSERT_EQ(H5Pget_nfilters(dcpl), 2) << name;
      unsigned flags = 0, config = 0, values[8];
      std::size_t num_values = 8;
      EXPECT_EQ(H5Pget_filter2(dcpl, 0, &flags, &num_values, values, 0, nullptr, &config),
                H5Z_FILTER_SHUFFLE)
          << name;
      num_values = 8;
      EXPECT_EQ(H5Pget_filter2(dcpl, 1, &flags, &num_values, values, 0, nullptr, &config),
                H5Z_FILTER_DEFLATE)
          << name;
      // Every frame's chunk is stored, smaller than its raw bytes where the row is large.
      const hsize_t stored = H5Dget_storage_size(dset);
      EXPECT_GT(stored, 0u) << name;
      hsize_t raw = kFrames;
      for (std::size_t i = 1; i < chunk.size(); ++i) raw *= chunk[i];
      raw *= std::string(name) == "/elements/intact" ? 1 : 8;
      EXPECT_LT(stored, raw) << name;
      H5Pclose(dcpl);
      H5Dclose(dset);
    }
    H5Fclose(file);
  }
}

TEST_F(RunFileTest, ElasticRunHasNoPlasticLawData) {
  const std::string path = Path("elastic.h5");
  WriteRun(path, MakeStatic(4, 3, /*has_frame=*/false), 2);
  RunReader reader(path);
  EXPECT_FALSE(reader.Static().has_plasticity);
  EXPECT_FALSE(reader.HasFailureCause());
  EXPECT_FALSE(reader.HasDamage());
  EXPECT_FALSE(reader.HasPlastic());
  EXPECT_TRUE(reader.ReadFailureCause().empty());
  std::vector<double> row;
  EXPECT_THROW(reader.ReadDamage(0, row), InputError);
  Frame f;
  f.failure_cause.assign(3, 1);  // stale buffers are cleared
  f.damage.assign(3, 0.5);
  reader.ReadFrame(1, f);
  EXPECT_TRUE(f.failure_cause.empty());
  EXPECT_TRUE(f.damage.empty());
  EXPECT_TRUE(f.plastic.empty());
}

TEST_F(RunFileTest, PlasticLawDataOfTheWrongShapeIsNamed) {
  const std::string path = Path("bad_cause.h5");
  {
    EditedRunFile f(path);  // 5 elements
    const hsize_t dims[1] = {3};
    const hid_t space = H5Screate_simple(1, dims, nullptr);
    H5Dclose(H5Dcreate2(f.file(), "/elements/failure_cause", H5T_STD_I8LE, space, H5P_DEFAULT,
                        H5P_DEFAULT, H5P_DEFAULT));
    H5Sclose(space);
  }
  EXPECT_EQ(OpenError(path), path + ": dataset '/elements/failure_cause': shape [3], expected [5]");
}

// A kill can leave the last frame without its damage row: the reader drops that frame.
TEST_F(RunFileTest, FrameWithoutItsDamageRowIsDropped) {
  const std::string path = Path("short_damage.h5");
  WritePlasticRun(path, MakeStatic(6, 5, true), 3);
  {
    const hid_t file = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    const hid_t d = H5Dopen2(file, "/elements/damage", H5P_DEFAULT);
    const hsize_t dims[2] = {2, 5};
    ASSERT_GE(H5Dset_extent(d, dims), 0);
    H5Dclose(d);
    H5Fclose(file);
  }
  RunReader reader(path);
  EXPECT_EQ(reader.NumFrames(), 2);
}

TEST_F(RunFileTest, AddedElementDataReadLikeTheWritersOwn) {
  const RunStatic run = MakeStatic(6, 5, /*has_frame=*/true);
  constexpr int kFrames = 3;
  const std::string written = Path("written.h5"), added = Path("added.h5");
  WritePlasticRun(written, run, kFrames);
  WriteRun(added, run, kFrames);
  std::vector<double> damage, plastic;
  Frame f;
  for (int k = 0; k < kFrames; ++k) {
    MakeFrame(run, k, f);
    AddPlasticData(run, f);
    damage.insert(damage.end(), f.damage.begin(), f.damage.end());
    plastic.insert(plastic.end(), f.plastic.begin(), f.plastic.end());
  }
  AddElementSeries(added, "damage", damage);
  AddElementSeries(added, "plastic", plastic);
  AddFailureCause(added, f.failure_cause);
  AddElementSeries(added, "damage", damage);  // replaces it
  const RunReader a(written), b(added);
  EXPECT_TRUE(b.Static().has_plasticity);
  EXPECT_EQ(b.ReadFailureCause(), a.ReadFailureCause());
  Frame fa, fb;
  for (int k = 0; k < kFrames; ++k) {
    a.ReadFrame(k, fa);
    b.ReadFrame(k, fb);
    ExpectSameValues(fb.damage, fa.damage);
    ExpectSameValues(fb.plastic, fa.plastic);
  }
  // Wrong sizes and names: one line naming the file.
  auto error = [](const std::function<void()>& write) {
    try {
      write();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  ExpectOneLineNamingFile(error([&] { AddElementSeries(added, "damage", {1.0, 2.0}); }), added);
  ExpectOneLineNamingFile(error([&] { AddElementSeries(added, "strain", damage); }), added);
  ExpectOneLineNamingFile(error([&] { AddFailureCause(added, {1}); }), added);
}

}  // namespace
}  // namespace rubble
