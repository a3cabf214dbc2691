// An MP4 file made playable while it downloads: the `moov` box (the index) moved before `mdat`
// (the samples), every chunk offset (`stco`, `co64`) shifted with the box it points into, as
// ffmpeg's `-movflags +faststart` does. OpenCV's VideoWriter writes `moov` last and takes no
// muxer options. The input is parsed as hostile: every box size is checked against its parent.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace lane {

// The bytes of `in` with `moov` first after the boxes that precede `mdat` (ftyp); `in` itself
// when `moov` already comes before every `mdat`. Throws std::runtime_error on a malformed file
// (a box past its parent's end, no moov, an offset outside the file, a 32-bit offset that would
// overflow).
std::vector<uint8_t> mp4_faststart(const std::vector<uint8_t>& in);

// The file rewritten in place (a temporary beside it, then renamed): false and `*error` set when
// it cannot be read, parsed or written; the file is then unchanged.
bool mp4_faststart_file(const std::string& path, std::string* error);

}  // namespace lane
