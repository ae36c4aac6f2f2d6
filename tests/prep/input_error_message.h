// Test helper: the message of the vessel::InputError a call throws, for checks that bad input
// is refused with a message naming the problem.
#pragma once

#include <functional>
#include <string>

#include "common/error.h"

namespace vessel::prep {

// The message of the InputError that `f` throws ("" if none; other exceptions propagate).
inline std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace vessel::prep
