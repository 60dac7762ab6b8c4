// Names of the outcome enums (see outcomes.hpp).
#include "rubble/engine/outcomes.hpp"

#include <array>

namespace rubble {
namespace {

// The inverse of ToString over every value of E.
template <typename E, std::size_t N>
std::optional<E> ParseName(std::string_view s, const std::array<E, N>& values) {
  for (const E v : values) {
    if (s == ToString(v)) return v;
  }
  return std::nullopt;
}

}  // namespace

const char* ToString(RunStatus s) {
  switch (s) {
    case RunStatus::kRunning:
      return "running";
    case RunStatus::kCompleted:
      return "completed";
    case RunStatus::kInterrupted:
      return "interrupted";
    case RunStatus::kFailed:
      return "failed";
  }
  return "failed";
}

std::optional<RunStatus> ParseRunStatus(std::string_view text) {
  if (text.starts_with("failed: ")) return RunStatus::kFailed;
  return ParseName(text, kRunStatuses);
}

const char* ToString(EndPhase p) {
  switch (p) {
    case EndPhase::kTEnd:
      return "t_end";
    case EndPhase::kRest:
      return "rest";
    case EndPhase::kQuiet:
      return "quiet";
    case EndPhase::kEquilibrium:
      return "equilibrium";
    case EndPhase::kFailure:
      return "failure";
    case EndPhase::kServiceFailure:
      return "service-failure";
    case EndPhase::kNoEquilibrium:
      return "no-equilibrium";
    case EndPhase::kYield:
      return "yield";
    case EndPhase::kBlowUp:
      return "blow-up";
    case EndPhase::kInterrupted:
      return "interrupted";
    case EndPhase::kWriteError:
      return "write-error";
  }
  return "unknown";
}

std::optional<EndPhase> ParseEndPhase(std::string_view s) { return ParseName(s, kEndPhases); }

const char* ToString(ServiceStatus s) {
  switch (s) {
    case ServiceStatus::kNone:
      return "";
    case ServiceStatus::kIntact:
      return "intact";
    case ServiceStatus::kPlasticised:
      return "plasticised";
    case ServiceStatus::kFailed:
      return "failed";
    case ServiceStatus::kNotConverged:
      return "not converged";
    case ServiceStatus::kNotChecked:
      return "not checked";
    case ServiceStatus::kUndetermined:
      return "undetermined (the run ended while equilibrating)";
  }
  return "unknown";
}

std::optional<ServiceStatus> ParseServiceStatus(std::string_view s) {
  return ParseName(s, kServiceStatuses);
}

std::optional<bool> CarriesServiceLoad(ServiceStatus s) {
  switch (s) {
    case ServiceStatus::kIntact:
    case ServiceStatus::kPlasticised:
      return true;
    case ServiceStatus::kFailed:
      return false;
    default:
      return std::nullopt;
  }
}

const char* ToString(CollapseClass c) {
  switch (c) {
    case CollapseClass::kUnknown:
      return "unknown";
    case CollapseClass::kNone:
      return "none";
    case CollapseClass::kPartial:
      return "partial";
    case CollapseClass::kTotal:
      return "total";
  }
  return "unknown";
}

std::optional<CollapseClass> ParseCollapseClass(std::string_view s) {
  return ParseName(s, kCollapseClasses);
}

const char* ToString(FailureCause c) {
  switch (c) {
    case FailureCause::kIntact:
      return "intact";
    case FailureCause::kTension:
      return "tension";
    case FailureCause::kCompression:
      return "compression";
    case FailureCause::kRotation:
      return "rotation";
    case FailureCause::kRemoved:
      return "removed";
  }
  return "unknown";
}

std::optional<FailureCause> ParseFailureCause(std::string_view s) {
  return ParseName(s, kFailureCauses);
}

std::optional<FailureCause> FailureCauseFromCode(int code) {
  if (code < 0 || code > 4) return std::nullopt;
  return static_cast<FailureCause>(code);
}

const char* ToString(MemberKind m) {
  switch (m) {
    case MemberKind::kNone:
      return "none";
    case MemberKind::kColumn:
      return "column";
    case MemberKind::kBeam:
      return "beam";
    case MemberKind::kSlab:
      return "slab";
  }
  return "unknown";
}

std::optional<MemberKind> ParseMemberKind(std::string_view s) { return ParseName(s, kMemberKinds); }

std::optional<MemberKind> MemberKindFromCode(int code) {
  if (code < -1 || code > 2) return std::nullopt;
  return static_cast<MemberKind>(code);
}

const char* ToString(StabilityMode m) {
  switch (m) {
    case StabilityMode::kNone:
      return "none";
    case StabilityMode::kTranslational:
      return "translational";
    case StabilityMode::kRotational:
      return "rotational";
    case StabilityMode::kContact:
      return "contact";
    case StabilityMode::kContactDamping:
      return "contact damping";
    case StabilityMode::kGlobalDamping:
      return "global damping";
  }
  return "unknown";
}

std::optional<StabilityMode> ParseStabilityMode(std::string_view s) {
  return ParseName(s, kStabilityModes);
}

}  // namespace rubble
