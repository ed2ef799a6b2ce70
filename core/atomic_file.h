#pragma once
// Atomic output: write to a temporary file in the destination's folder, then rename over the
// destination, so a reader never sees a half-written file and a failed run leaves nothing behind.

#include <functional>
#include <iosfwd>
#include <string>

namespace mfdc {

/// Writes `path` atomically: `write` fills a stream opened on `path`.tmp.<pid>; on success the
/// temporary is renamed to `path`, on any exception it is removed and the exception rethrown.
/// Creates missing parent folders. Throws InputError when the file cannot be written.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Same, for content already in memory.
void WriteFileAtomically(const std::string& path, const std::string& content);

/// Reads a whole file into a string; throws InputError naming the file when it cannot be read.
std::string ReadWholeFile(const std::string& path);

}  // namespace mfdc
