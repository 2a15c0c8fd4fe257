#pragma once

// DMASK_CHECK(condition): aborts with the condition and its place when a
// programmer error breaks a contract. Recoverable failures return a Status.

#include <cstdio>
#include <cstdlib>

#define DMASK_CHECK(condition)                                                           \
  do {                                                                                   \
    if (!(condition)) {                                                                  \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #condition); \
      std::abort();                                                                      \
    }                                                                                    \
  } while (false)
