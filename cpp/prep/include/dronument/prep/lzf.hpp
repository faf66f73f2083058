// SPDX-License-Identifier: BSD-3-Clause
// LZF decompression (the codec of PCD's binary_compressed clouds).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace dronument {

/// Decompresses `size` bytes of LZF data into exactly `expected_size` bytes; throws
/// std::runtime_error on corrupt or truncated input.
std::string lzf_decompress(const uint8_t* data, size_t size, size_t expected_size);

}  // namespace dronument
