#pragma once
// Error types. Errors on user input (files, options, scenarios) throw `InputError` with a message
// that names the file, line, column or option and what was expected; numerical trouble that the
// caller should report (rank deficiency, divergence, infeasibility) throws `NumericalError` where it
// cannot be returned as a status. Programmer errors use assert.

#include <stdexcept>
#include <string>
#include <utility>

namespace mfdc {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad input from the user: a file, an option or a scenario. The message is one line.
class InputError : public Error {
 public:
  using Error::Error;
};

/// A computation that cannot give a trustworthy result (e.g. a rank-deficient library).
class NumericalError : public Error {
 public:
  using Error::Error;
};

/// The refusal of an `IsValid(std::string* error)` check: stores `message` in *error (when
/// given) and returns false, so that a check reads `if (bad) return Refuse(error, ...);`.
inline bool Refuse(std::string* error, std::string message) {
  if (error != nullptr) *error = std::move(message);
  return false;
}

}  // namespace mfdc
