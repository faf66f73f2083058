// SPDX-License-Identifier: BSD-3-Clause
#include "dronument/prep/lzf.hpp"

#include <stdexcept>

namespace dronument {

std::string lzf_decompress(const uint8_t* data, size_t size, size_t expected_size) {
  std::string out;
  out.reserve(expected_size);
  size_t i = 0;
  while (i < size) {
    const unsigned ctrl = data[i++];
    if (ctrl < 32) {  // a run of ctrl + 1 literal bytes
      const size_t n = ctrl + 1;
      if (i + n > size || out.size() + n > expected_size)
        throw std::runtime_error("corrupt LZF data: literal run overflows");
      out.append(reinterpret_cast<const char*>(data + i), n);
      i += n;
      continue;
    }
    // A back reference: length (ctrl >> 5) + 2, or 7 + next byte + 2; offset from 13 bits.
    size_t length = ctrl >> 5;
    if (length == 7) {
      if (i >= size) throw std::runtime_error("corrupt LZF data: truncated back reference");
      length += data[i++];
    }
    length += 2;
    if (i >= size) throw std::runtime_error("corrupt LZF data: truncated back reference");
    const size_t offset = ((ctrl & 0x1f) << 8) + data[i++] + 1;
    if (offset > out.size() || out.size() + length > expected_size) {
      throw std::runtime_error("corrupt LZF data: back reference out of range");
    }
    for (size_t k = 0; k < length; ++k) out.push_back(out[out.size() - offset]);  // may overlap
  }
  if (out.size() != expected_size) {
    throw std::runtime_error("corrupt LZF data: decompressed " + std::to_string(out.size()) +
                             " bytes, expected " + std::to_string(expected_size));
  }
  return out;
}

}  // namespace dronument
