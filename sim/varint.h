// LEB128 varints and zigzag signed deltas: the byte coding of the `.tsev` event streams
// (traces/events.cpp) and of the fast model's recorded inputs (arch/fast_inputs.cpp).
#pragma once

#include <cstdint>
#include <vector>

namespace tessera {

inline void varint(std::vector<uint8_t>& b, uint64_t v) {
  while (v >= 0x80) {
    b.push_back(uint8_t(v) | 0x80);
    v >>= 7;
  }
  b.push_back(uint8_t(v));
}
inline uint64_t zigzag(int64_t v) { return (uint64_t(v) << 1) ^ uint64_t(v >> 63); }
inline int64_t unzigzag(uint64_t v) { return int64_t(v >> 1) ^ -int64_t(v & 1); }

}  // namespace tessera
