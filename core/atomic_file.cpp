#include "core/atomic_file.h"

#include <fmt/format.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "core/error.h"

namespace mfdc {

void WriteFileAtomically(const std::string& path, const std::function<void(std::ostream&)>& write) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  std::error_code ec;
  // Before any work: a folder in the way would otherwise surface as a rename error about the
  // temporary file.
  if (fs::is_directory(target, ec)) {
    throw InputError(fmt::format("{}: is a folder; expected the name of a file to write (a path inside the folder, "
                                 "for instance)", path));
  }
  if (target.has_parent_path()) {
    fs::create_directories(target.parent_path(), ec);
    if (ec) {
      throw InputError(fmt::format("{}: cannot create folder '{}': {}", path,
                                   target.parent_path().string(), ec.message()));
    }
  }
  const std::string tmp = fmt::format("{}.tmp.{}", path, static_cast<long>(::getpid()));
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw InputError(fmt::format("{}: cannot open '{}' for writing: {}", path, tmp, std::strerror(errno)));
      write(out);
      out.flush();
      if (!out) throw InputError(fmt::format("{}: write failed: {}", tmp, std::strerror(errno)));
    }
    fs::rename(tmp, target, ec);
    if (ec) throw InputError(fmt::format("{}: cannot rename '{}' into place: {}", path, tmp, ec.message()));
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

void WriteFileAtomically(const std::string& path, const std::string& content) {
  WriteFileAtomically(path, [&](std::ostream& out) { out.write(content.data(), static_cast<std::streamsize>(content.size())); });
}

std::string ReadWholeFile(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(fmt::format("{}: cannot open: {}", path, std::strerror(errno)));
  std::string data;
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) data.append(buf, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw InputError(fmt::format("{}: read error", path));
  return data;
}

bool IsSafeFileName(std::string_view name) {
  if (name.empty() || name.size() > 100 || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '.' || c == '_' || c == '-';
  });
}

std::size_t RemoveStaleTemporaries(const std::vector<std::string>& paths) {
  namespace fs = std::filesystem;
  std::map<fs::path, std::set<std::string>> by_folder;
  for (const auto& p : paths) {
    const fs::path path(p);
    by_folder[path.parent_path().empty() ? fs::path(".") : path.parent_path()].insert(path.filename().string() + ".tmp.");
  }
  std::size_t removed = 0;
  for (const auto& [folder, prefixes] : by_folder) {
    std::error_code ec;
    for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      const auto dot = name.rfind(".tmp.");
      if (dot == std::string::npos || !prefixes.count(name.substr(0, dot + 5))) continue;
      long pid = 0;
      const char* digits = name.data() + dot + 5;
      const auto [end_digits, error] = std::from_chars(digits, name.data() + name.size(), pid);
      if (error != std::errc() || end_digits != name.data() + name.size() || pid <= 0) continue;
      if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // still running (or not ours to ask)
      std::error_code remove_ec;
      if (fs::remove(it->path(), remove_ec)) ++removed;
    }
  }
  return removed;
}

}  // namespace mfdc
