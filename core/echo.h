#pragma once
// Input echoed in a message: every message shows what it found in the same form, whatever the
// input held (docs/input-rules.md).

#include <cstddef>
#include <string>
#include <string_view>

namespace mfdc {

/// `text` as a message may show it: printable ASCII and well-formed UTF-8 characters as they are,
/// every other byte (control bytes, NUL, DEL, a byte of no UTF-8 character) as \xNN, cut after at
/// most `max_chars` bytes of `text` (at a character's end) with "... (N bytes)" appended: one
/// printable, valid UTF-8 line of at most about 4 max_chars + 20 bytes. Echo of an echo changes
/// nothing but the cut, so a message may be passed through it once more where it leaves the
/// program (stderr, summary.csv).
std::string Echo(std::string_view text, std::size_t max_chars = 60);

/// The longest message the program prints or records (stderr, summary.csv), in bytes of its text.
inline constexpr std::size_t kMaxMessageBytes = 1000;

}  // namespace mfdc
