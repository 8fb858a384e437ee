// CRC-32 (the zlib / PNG / gzip polynomial, reflected): equal to zlib's crc32(0, data, bytes) for any
// input, with carry-less multiplication folding where the CPU has it (several GB/s against zlib's
// 0.5 GB/s here: a fast re-cost checks every section of a 16 MB file).
#pragma once
#include <cstddef>
#include <cstdint>

namespace tessera::trace {

uint32_t crc32_of(const uint8_t* data, size_t bytes);

}  // namespace tessera::trace
