#pragma once
// One exception type for every user-facing failure: the message is what the user reads,
// so it names the file, line or option and says what to do.
#include <stdexcept>
#include <string>

namespace poredry {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace poredry
