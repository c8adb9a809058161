#pragma once
// Status plumbing that abseil 20220623 does not ship yet.

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define DUET_STATUS_CONCAT_INNER(a, b) a##b
#define DUET_STATUS_CONCAT(a, b) DUET_STATUS_CONCAT_INNER(a, b)

// Returns from the enclosing function when `expr` (an absl::Status) is not OK.
#define DUET_RETURN_IF_ERROR(expr)                 \
  do {                                             \
    ::absl::Status duet_status_ = (expr);          \
    if (!duet_status_.ok()) return duet_status_;   \
  } while (false)

// `DUET_ASSIGN_OR_RETURN(auto x, MakeX());` unwraps an absl::StatusOr<T> or returns its error.
#define DUET_ASSIGN_OR_RETURN(lhs, expr)                                       \
  DUET_ASSIGN_OR_RETURN_IMPL(DUET_STATUS_CONCAT(duet_statusor_, __LINE__), lhs, expr)
#define DUET_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                               \
  if (!tmp.ok()) return tmp.status();              \
  lhs = std::move(tmp).value()

namespace duet {

// absl::ErrnoToStatus with the failing call named: "open(/x/y): No such file or directory".
absl::Status ErrnoStatus(int error_number, std::string_view what);

}  // namespace duet
