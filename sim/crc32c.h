// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78, initial and final xor 0xFFFFFFFF): transaction
// elimination's block signature (arch/) and the section checksums of model event files from version 5
// (traces/events.cpp). With the CPU's instruction where the build has SSE4.2; crc32c_table is the
// portable code it must equal. `crc` continues an earlier result: crc32c(b, n, crc32c(a, m)) is the CRC
// of a followed by b.
#pragma once
#include <cstddef>
#include <cstdint>

namespace tessera {

uint32_t crc32c(const uint8_t* data, size_t bytes, uint32_t crc = 0);
uint32_t crc32c_table(const uint8_t* data, size_t bytes, uint32_t crc = 0);

}  // namespace tessera
