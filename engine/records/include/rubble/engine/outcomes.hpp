// The engine's named outcomes and classifications: the words the run file (docs/hdf5-schema.md),
// the JSON outputs and the CLI spell, as types. Each enum has one ToString (the word written)
// and one Parse (its inverse; std::nullopt for a word the engine never wrote). Engine,
// analysis, render and the apps compare these enums, never the words.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace rubble {

// How a run stands: the root attribute `status` ("running", "completed", "interrupted", or
// "failed: WHY"; RunResult::status is the same text).
enum class RunStatus { kRunning, kCompleted, kInterrupted, kFailed };
const char* ToString(RunStatus s);  // "running", "completed", "interrupted", "failed"
// The status text's kind: "failed" and "failed: ..." are kFailed; std::nullopt for a text the
// engine never writes.
std::optional<RunStatus> ParseRunStatus(std::string_view text);

// What ended a run: the root attribute `end_phase` (RunResult::end_phase).
enum class EndPhase {
  kTEnd,            // "t_end": reached t_end
  kRest,            // "rest": at rest after the removal (protocol.stop_at_rest)
  kQuiet,           // "quiet": nothing failed or yielded, motion not growing (quiet_duration)
  kEquilibrium,     // "equilibrium": stopped at the service equilibrium (stop_at_equilibrium)
  kFailure,         // "failure": first failure after the removal (stop_at_failure)
  kServiceFailure,  // "service-failure": an element failed while equilibrating
  kNoEquilibrium,   // "no-equilibrium": the static solve did not converge
  kYield,           // "yield": the static solve stopped at a yield (static_stop_at_yield)
  kBlowUp,          // "blow-up": the integration blew up
  kInterrupted,     // "interrupted": stopped by the user (SIGINT)
  kWriteError,      // "write-error": the run file could not be written
};
const char* ToString(EndPhase p);
std::optional<EndPhase> ParseEndPhase(std::string_view s);

// How the intact structure carried the service load: the root attribute `service_status`
// (RunResult::service_status), written with a [protocol] only.
enum class ServiceStatus {
  kNone,          // "": no [protocol] (never written to the run file)
  kIntact,        // "intact": no element yielded
  kPlasticised,   // "plasticised": some yielded (the paper's alpha < alpha_y,I)
  kFailed,        // "failed": an element failed under the service load
  kNotConverged,  // "not converged": the static solve found no equilibrium
  kNotChecked,    // "not checked": protocol without equilibration
  kUndetermined,  // "undetermined (the run ended while equilibrating)"
};
const char* ToString(ServiceStatus s);
std::optional<ServiceStatus> ParseServiceStatus(std::string_view s);
// Whether the status says the intact structure carried its service load: true for intact and
// plasticised, false for failed, std::nullopt otherwise.
std::optional<bool> CarriesServiceLoad(ServiceStatus s);

// The extent of a collapse from the demolition ratio (analysis; docs/analysis.md): DR
// unavailable, DR = 0, 0 < DR < 1, DR = 1.
enum class CollapseClass { kUnknown, kNone, kPartial, kTotal };
const char* ToString(CollapseClass c);  // "unknown", "none", "partial", "total"
std::optional<CollapseClass> ParseCollapseClass(std::string_view s);

// Why an element failed: the `/elements/failure_cause` codes of the run file.
enum class FailureCause : std::int8_t {
  kIntact = 0,
  kTension = 1,
  kCompression = 2,
  kRotation = 3,
  kRemoved = 4,  // deleted by the protocol (column removal), not a failure
};
const char* ToString(FailureCause c);  // "intact", "tension", "compression", "rotation", "removed"
std::optional<FailureCause> ParseFailureCause(std::string_view s);
// The cause of a run-file code; std::nullopt for codes outside 0..4.
std::optional<FailureCause> FailureCauseFromCode(int code);

// Member kind of an element or node in a generated frame (`element_kind`, `node_kind` codes);
// kNone for explicit scenes.
enum class MemberKind : std::int8_t { kNone = -1, kColumn = 0, kBeam = 1, kSlab = 2 };
const char* ToString(MemberKind m);  // "none", "column", "beam", "slab"
std::optional<MemberKind> ParseMemberKind(std::string_view s);
// The kind of a run-file code; std::nullopt for codes outside -1..2.
std::optional<MemberKind> MemberKindFromCode(int code);

// The mode that bounds the time step (Model::EstimateStability, Simulation).
enum class StabilityMode {
  kNone,            // "none": nothing bounds dt (no elements, no contacts)
  kTranslational,   // "translational": axial/bending stiffness of an element
  kRotational,      // "rotational": rotational stiffness of an element
  kContact,         // "contact": contact stiffness
  kContactDamping,  // "contact damping": contact damping on the real axis
  kGlobalDamping,   // "global damping": simulation.global_damping
};
const char* ToString(StabilityMode m);
std::optional<StabilityMode> ParseStabilityMode(std::string_view s);

// Every value of each enum, in declaration order: what Parse* search and what lists the
// words (the Python module's rubble.words).
inline constexpr std::array kRunStatuses{RunStatus::kRunning, RunStatus::kCompleted,
                                         RunStatus::kInterrupted, RunStatus::kFailed};
inline constexpr std::array kEndPhases{
    EndPhase::kTEnd,    EndPhase::kRest,           EndPhase::kQuiet,         EndPhase::kEquilibrium,
    EndPhase::kFailure, EndPhase::kServiceFailure, EndPhase::kNoEquilibrium, EndPhase::kYield,
    EndPhase::kBlowUp,  EndPhase::kInterrupted,    EndPhase::kWriteError};
inline constexpr std::array kServiceStatuses{
    ServiceStatus::kNone,        ServiceStatus::kIntact,       ServiceStatus::kPlasticised,
    ServiceStatus::kFailed,      ServiceStatus::kNotConverged, ServiceStatus::kNotChecked,
    ServiceStatus::kUndetermined};
inline constexpr std::array kCollapseClasses{CollapseClass::kUnknown, CollapseClass::kNone,
                                             CollapseClass::kPartial, CollapseClass::kTotal};
inline constexpr std::array kFailureCauses{FailureCause::kIntact, FailureCause::kTension,
                                           FailureCause::kCompression, FailureCause::kRotation,
                                           FailureCause::kRemoved};
inline constexpr std::array kMemberKinds{MemberKind::kNone, MemberKind::kColumn, MemberKind::kBeam,
                                         MemberKind::kSlab};
inline constexpr std::array kStabilityModes{
    StabilityMode::kNone,    StabilityMode::kTranslational,  StabilityMode::kRotational,
    StabilityMode::kContact, StabilityMode::kContactDamping, StabilityMode::kGlobalDamping};

}  // namespace rubble
