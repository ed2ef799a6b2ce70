#pragma once
// Error types. Errors on user input (files, options, scenarios) throw `InputError` with a message
// that names the file, line, column or option and what was expected; numerical trouble that the
// caller should report (rank deficiency, divergence, infeasibility) throws `NumericalError` where it
// cannot be returned as a status. Programmer errors use assert.

#include <stdexcept>
#include <string>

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

}  // namespace mfdc
