#pragma once

// absl::Status helpers used across dmask. Recoverable failures (bad files,
// bad requests) travel as absl::Status / absl::StatusOr with a message that
// names the file or field; CHECK-style aborts are for programmer errors only.

#include "absl/status/status.h"
#include "absl/status/statusor.h"

#define DMASK_INTERNAL_CONCAT_(a, b) a##b
#define DMASK_INTERNAL_CONCAT(a, b) DMASK_INTERNAL_CONCAT_(a, b)

// Returns from the enclosing function when `expr` is not OK.
#define DMASK_RETURN_IF_ERROR(expr)                \
  do {                                             \
    ::absl::Status dmask_status_ = (expr);         \
    if (!dmask_status_.ok()) return dmask_status_; \
  } while (false)

// DMASK_ASSIGN_OR_RETURN(auto x, F()) assigns the value of a StatusOr or
// returns its error.
#define DMASK_ASSIGN_OR_RETURN(lhs, expr) \
  DMASK_INTERNAL_ASSIGN_OR_RETURN(DMASK_INTERNAL_CONCAT(dmask_statusor_, __LINE__), lhs, expr)
// `tmp` is a name and `lhs` may be a declaration (`auto x`): neither can be
// parenthesized.
// NOLINTBEGIN(bugprone-macro-parentheses)
#define DMASK_INTERNAL_ASSIGN_OR_RETURN(tmp, lhs, expr) \
  auto tmp = (expr);                                    \
  if (!tmp.ok()) return std::move(tmp).status();        \
  lhs = std::move(tmp).value()
// NOLINTEND(bugprone-macro-parentheses)
