#pragma once
// Atomic output: write to a temporary file in the destination's folder, then rename over the
// destination, so a reader never sees a half-written file and a failed run leaves nothing behind.

#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>
#include <vector>

namespace mfdc {

/// Writes `path` atomically: `write` fills a stream opened on `path`.tmp.<pid>; on success the
/// temporary is renamed to `path`, on any exception it is removed and the exception rethrown.
/// Creates missing parent folders. Throws InputError when the file cannot be written.
void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write);

/// Same, for content already in memory.
void WriteFileAtomically(const std::string& path, const std::string& content);

/// Reads a whole file into a string; throws InputError naming the file when it cannot be read.
std::string ReadWholeFile(const std::string& path);

/// The rule for names that become file names inside an output folder (agents' logs): 1 to 100
/// characters of [A-Za-z0-9._-], not starting with '.', so a name can neither leave the folder
/// nor hide in it.
inline constexpr const char* kSafeFileNameRule = "1 to 100 characters of [A-Za-z0-9._-], not starting with '.'";
bool IsSafeFileName(std::string_view name);

/// Removes the temporaries WriteFileAtomically leaves when a process is killed between opening
/// and renaming: `path`.tmp.<pid> for each of `paths` whose process <pid> no longer runs. One
/// listing per folder. Returns how many were removed.
std::size_t RemoveStaleTemporaries(const std::vector<std::string>& paths);

}  // namespace mfdc
