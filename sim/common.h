// Shared vocabulary of the functional pipeline: errors and small helpers.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>

namespace tessera {

inline constexpr const char* kVersion = "0.1.0";

// The user's input is wrong (bad file, flag, key or value): reported in one line, exit code 2.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Tessera itself is wrong: a broken invariant, reported with its name, exit code 3.
struct InternalError : std::logic_error {
  using std::logic_error::logic_error;
};

#define TESSERA_CHECK(cond, what)                                                             \
  do {                                                                                        \
    if (!(cond)) throw ::tessera::InternalError(std::string("invariant broken: ") + (what) + \
                                                " (" __FILE__ ":" + std::to_string(__LINE__) + ")"); \
  } while (0)

}  // namespace tessera
