// The `tsev` fuzz target (targets.h); one file per target so each libFuzzer executable links only its parser.
#include "targets.h"

#include <zlib.h>

#include <algorithm>
#include <cstring>

#include "sim/common.h"
#include "sim/device.h"
#include "traces/events.h"

#include "common.h"

namespace tessera::fuzz {

std::vector<uint8_t> tsev_from_split(const uint8_t* data, size_t size) {
  auto take_u32 = [&](size_t at) -> uint32_t {
    uint32_t v = 0;
    for (size_t k = 0; k < 4 && at + k < size; ++k) v |= uint32_t(data[at + k]) << (8 * k);
    return v;
  };
  const size_t body = size > 8 ? size - 8 : 0;
  const size_t meta_n = std::min<size_t>(take_u32(0), body);
  const size_t res_n = std::min<size_t>(take_u32(4), body - meta_n);
  const uint8_t* p = data + std::min<size_t>(size, 8);
  const uint8_t* meta = p;
  const uint8_t* res = p + meta_n;
  const uint8_t* raw = res + res_n;
  const size_t raw_n = body - meta_n - res_n;
  std::vector<uint8_t> deflated(compressBound(uLong(raw_n)));
  uLongf deflated_n = uLongf(deflated.size());
  if (compress2(deflated.data(), &deflated_n, raw, uLong(raw_n), 1) != Z_OK) deflated_n = 0;
  deflated.resize(deflated_n);
  auto crc = [](const uint8_t* q, size_t n) { return uint32_t(crc32(crc32(0L, Z_NULL, 0), q, uInt(n))); };
  // The header as traces/events.cpp writes it: magic, version, section count, then per section offset,
  // stored bytes, raw bytes and crc32, then the header's own crc32; little-endian.
  std::vector<uint8_t> out;
  auto put = [&](uint64_t v, int bytes) {
    for (int k = 0; k < bytes; ++k) out.push_back(uint8_t(v >> (8 * k)));
  };
  const uint8_t magic[8] = {'T', 'S', 'E', 'V', 'E', 'N', 'T', 0x1A};
  out.insert(out.end(), magic, magic + 8);
  put(2, 4);  // the split form is a version-2 file (tile ops inline in the events); version 3 comes whole
  put(3, 4);
  const struct {
    const uint8_t* p;
    size_t n, raw;
  } secs[3] = {{meta, meta_n, meta_n}, {res, res_n, res_n}, {deflated.data(), deflated.size(), raw_n}};
  uint64_t offset = 8 + 4 + 4 + 3 * 28 + 4;
  for (const auto& s : secs) {
    put(offset, 8), put(s.n, 8), put(s.raw, 8), put(crc(s.p, s.n), 4);
    offset += s.n;
  }
  put(crc(out.data(), out.size()), 4);
  for (const auto& s : secs) out.insert(out.end(), s.p, s.p + s.n);
  return out;
}

bool tsev(const uint8_t* data, size_t size) {
  const bool container = size >= 8 && std::memcmp(data, "TSEVENT\x1a", 8) == 0;
  const std::vector<uint8_t> file = container ? std::vector<uint8_t>(data, data + size) : tsev_from_split(data, size);
  const std::string path = write_scratch("input.tsev", file.data(), file.size());
  try {
    const trace::EventReader reader(path);
    for (const auto& span : reader.frame_spans()) (void)reader.frame_stats(span);
    Device dev;
    PipelineObserver none;  // the models' side is fuzzed through the decoded events, not their costs
    reader.replay(dev, none, {});
    return true;
  } catch (const InputError& e) {
    note_refusal(e.what());
    return false;
  }
}

}  // namespace tessera::fuzz
