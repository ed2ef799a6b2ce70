#pragma once
// Input echoed in a message: every message shows what it found in the same form, whatever the
// input held (docs/input-rules.md).

#include <cstddef>
#include <string>
#include <string_view>

namespace mfdc {

/// `text` as a message may show it: bytes outside printable ASCII (control bytes, NUL, bytes of
/// UTF-8 sequences) as \xNN, cut after `max_chars` input bytes with "... (N bytes)" appended:
/// one printable line of at most about 4 max_chars + 20 characters. Echo of an echo changes
/// nothing but the cut, so a message may be passed through it once more where it leaves the
/// program (stderr, summary.csv).
std::string Echo(std::string_view text, std::size_t max_chars = 60);

}  // namespace mfdc
