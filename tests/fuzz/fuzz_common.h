#pragma once
// Shared by the libFuzzer targets (tests/fuzz/fuzz_*.cpp): a reader of outside data may refuse
// its input with mfdc::Error (InputError, NumericalError), whose message must then be one
// printable line (core/echo.h) of at most 1,000 bytes naming the source, with no text of the JSON
// library; anything else (another exception, a crash, a sanitizer report, a message of another
// form) is a finding.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "core/echo.h"
#include "core/error.h"

namespace mfdc::fuzz {

inline std::string_view AsText(const unsigned char* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

inline void CheckMessage(const std::string& message, const char* source, std::string_view input) {
  const bool printable = Echo(message, message.size()) == message;  // no control bytes, valid UTF-8
  const bool library_text =
      message.find("json.exception") != std::string::npos && input.find("json.exception") == std::string_view::npos;
  if (message.find(source) == std::string::npos || !printable || library_text || message.size() > kMaxMessageBytes) {
    std::fprintf(stderr, "bad refusal message (%zu bytes): %s\n", message.size(), message.c_str());
    std::abort();
  }
}

/// Writes `input` to this process's scratch file for readers that take a path (the same file each
/// time) and returns its path, or "" when it cannot be written. On /dev/shm (memory) when there
/// is one: on a disk, writing it cost more than the reading (CSV targets ran at about 350 inputs/s).
inline const std::string& ScratchPath() {
  static const std::string path =
      std::string(::access("/dev/shm", W_OK) == 0 ? "/dev/shm/" : "/tmp/") + "mfdc_fuzz_" + std::to_string(::getpid()) + ".csv";
  return path;
}
inline const std::string& WriteScratchFile(std::string_view input) {
  static const bool removed_at_exit = std::atexit([] { std::remove(ScratchPath().c_str()); }) == 0;
  static_cast<void>(removed_at_exit);
  static const std::string none;
  const std::string& path = ScratchPath();
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return none;
  const bool written = std::fwrite(input.data(), 1, input.size(), f) == input.size();
  return std::fclose(f) == 0 && written ? path : none;
}

/// Runs `read` on `input`; a refusal must carry a message of the tool's form.
template <typename Read>
void Refusable(const char* source, std::string_view input, Read read) {
  try {
    read();
  } catch (const Error& e) {
    CheckMessage(e.what(), source, input);
  }
}

}  // namespace mfdc::fuzz
